-- One RE2 pass over the narratives, as insert_types.sql's rule_pattern.sql and rule_screen.sql
-- test it: the share of narratives that $regex ($flags) matches. One row.
select avg(regexp_matches(narrative, $regex, $flags)::int)
from narratives
