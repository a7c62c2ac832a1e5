-- A positive number (a survey weight) as a struct (v, s), a fragment of report_fields.sql ({n} = the
-- field's number): empty = missing; a finite number > 0 = ok; anything else (0, negative, text) invalid.
case
    when r{n} is null then struct_pack(v := null::double, s := 'missing')
    when try_cast(r{n} as double) > 0 and isfinite(try_cast(r{n} as double))
        then struct_pack(v := try_cast(r{n} as double), s := 'ok')
    else struct_pack(v := null::double, s := 'invalid')
end
