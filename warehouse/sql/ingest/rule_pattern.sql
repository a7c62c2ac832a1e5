-- rule_hits from a "pattern" rule ($i, over the fields at positions $idx): the rule columns match $pattern once the spans matching
-- $unless are removed ($flags: RE2 options, 'i' for case-insensitive).
-- Grain: one row per new report the rule fires for.
insert into rule_hits
with

texts as (                 -- grain: one row per new report
    select report_id, array_to_string(list_select(fields, $idx), chr(10)) as txt
    from classified
    where status = 'new'
)

select report_id, $i
from texts
where regexp_matches(regexp_replace(txt, $unless, ' ', 'g' || $flags), $pattern, $flags)
