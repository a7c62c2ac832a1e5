-- A "pattern" rule with `unless`, as an expression over one record's fields (a fragment of
-- insert_types.sql, {n} = the rule's number): the rule columns ({columns}, joined by
-- newlines) match $pattern_{n} once the spans matching $unless_{n} are replaced by a space
-- ($flags_{n}: RE2 options, 'i' for case-insensitive; $replace_flags_{n} adds 'g').
regexp_matches(regexp_replace(array_to_string({columns}, chr(10)), $unless_{n}, ' ',
                              $replace_flags_{n}),
               $pattern_{n}, $flags_{n})
