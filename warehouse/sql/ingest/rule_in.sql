-- An "in" rule, as an expression over one record's fields (a fragment of insert_types.sql, {n} =
-- the rule's number): a rule column's value (trimmed, upper-cased) is in $values_{n}; {columns} =
-- the rule columns' staged values, a list literal of their columns.
list_has_any($values_{n}, list_transform({columns}, lambda v: upper(trim(v))))
