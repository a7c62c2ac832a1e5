-- report_types from a "pattern" rule: the rule columns match $pattern once the spans matching
-- $unless are removed ($flags: RE2 options, 'i' for case-insensitive).
-- Grain: one row per (source, report_id, accident_type); an earlier rule for the type wins.
insert or ignore into report_types (source, report_id, accident_type, rule)
with

texts as (                 -- grain: one row per new report
    select report_id, array_to_string(rule_inputs[$i], chr(10)) as txt
    from classified
    where status = 'new'
)

select $source, report_id, $type, $rule
from texts
where regexp_matches(regexp_replace(txt, $unless, ' ', 'g' || $flags), $pattern, $flags)
