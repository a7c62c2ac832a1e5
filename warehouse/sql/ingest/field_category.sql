-- A categorical field as a struct (v := its meaning, s), a fragment of report_fields.sql ({n} = the
-- field's number): the raw text, trimmed and upper-cased, is looked up in $keys_{n} and means the
-- same position of $values_{n}; '' there means unknown (missing). Empty = missing; a value the
-- table lacks is invalid. Without a table ($keyed_{n} false) the value is the lower-cased text.
case
    when r{n} is null then struct_pack(v := null::varchar, s := 'missing')
    when not $keyed_{n} then struct_pack(v := lower(r{n}), s := 'ok')
    when list_position($keys_{n}, upper(r{n})) is null then struct_pack(v := null::varchar, s := 'invalid')
    when $values_{n}[list_position($keys_{n}, upper(r{n}))] = '' then struct_pack(v := null::varchar, s := 'missing')
    else struct_pack(v := $values_{n}[list_position($keys_{n}, upper(r{n}))], s := 'ok')
end
