-- An "in" rule, as an expression over one record's fields (a fragment of insert_types.sql, {n} =
-- the rule's number): a rule column's value (trimmed, upper-cased) is in $values_{n}; $idx_{n} =
-- the rule columns' positions in fields.
list_has_any($values_{n}, list_transform(list_select(fields, $idx_{n}), lambda v: upper(trim(v))))
