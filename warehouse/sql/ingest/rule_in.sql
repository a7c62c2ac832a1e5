-- An "in" rule's test of one rule column, as an expression over one record's fields (a fragment
-- of insert_types.sql, {n} = the rule's number, {column} = the column's staged value): its value,
-- trimmed and upper-cased, is in $values_{n}. A rule with several columns fires when any of them
-- passes (the tests joined with `or`): a scalar test per column, no per-row list and lambda.
list_contains($values_{n}, upper(trim({column})))
