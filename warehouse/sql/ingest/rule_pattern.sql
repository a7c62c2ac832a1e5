-- A "pattern" rule without `unless`, as an expression over one record's fields (a fragment of
-- insert_types.sql, {n} = the rule's number): the rule columns' text ({text}: the one column
-- itself, or the columns joined by newlines) matches $pattern_{n} ($flags_{n}: RE2 options, 'i'
-- for case-insensitive). The pattern is a constant of the statement, so DuckDB compiles it once.
regexp_matches({text}, $pattern_{n}, $flags_{n})
