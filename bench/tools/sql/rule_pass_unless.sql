-- A rule with `unless`, as insert_types.sql's rule_pattern_unless.sql tests it: the share of
-- narratives that $regex ($flags) matches once the spans matching $unless are replaced. One row.
select avg(regexp_matches(regexp_replace(narrative, $unless, ' ', $replace_flags), $regex, $flags)::int)
from narratives
