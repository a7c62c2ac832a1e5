-- A positive integer id (a PSU) as a struct (v := its canonical text, s), a fragment of
-- report_fields.sql ({n} = the field's number): '89' and '89.0' are both '89'; empty = missing;
-- anything else (0, negative, fractional, text) invalid.
case
    when r{n} is null then struct_pack(v := null::varchar, s := 'missing')
    when try_cast(r{n} as double) >= 1 and try_cast(r{n} as double) = floor(try_cast(r{n} as double))
         and try_cast(r{n} as double) < 9e15
        then struct_pack(v := cast(cast(try_cast(r{n} as double) as bigint) as varchar), s := 'ok')
    else struct_pack(v := null::varchar, s := 'invalid')
end
