-- A categorical field's meaning, a fragment as field_age.sql: the text, upper-cased, is looked up in
-- $keys_{n} and means the same position of $values_{n} ('' there means unknown: null); a value the
-- table lacks is null. Without a table ($keyed_{n} false) the value is the lower-cased text.
case
    when not $keyed_{n} then lower({raw})
    else nullif($values_{n}[list_position($keys_{n}, upper({raw}))], '')
end
