-- A type's screen, as an expression over one record's fields (a fragment of insert_types.sql,
-- {t} = the type's number, {g} = the rule text's number among the type's): the rule text ({text})
-- matches $screen_{t}_{g}, the alternation of the patterns and `unless` regexes of the type's
-- pattern rules on that text, each in a group with its own flags ('(?i:...)'). One regex pass
-- instead of one per rule: where it does not match, none of those rules can fire.
regexp_matches({text}, $screen_{t}_{g})
