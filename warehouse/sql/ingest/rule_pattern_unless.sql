-- A "pattern" rule with `unless`, as an expression over one record's fields (a fragment of
-- insert_types.sql, {n} = the rule's number): the rule columns' text ({text}: the one column
-- itself, or the columns joined by newlines) matches $pattern_{n} once the spans matching
-- $unless_{n} are replaced by a space ($flags_{n}: RE2 options, 'i' for case-insensitive;
-- $replace_flags_{n} adds 'g').
regexp_matches(regexp_replace({text}, $unless_{n}, ' ', $replace_flags_{n}), $pattern_{n}, $flags_{n})
