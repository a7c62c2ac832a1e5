-- rule_hits from a "keywords" rule ($i, over the fields at positions $idx): a rule column contains one of $values (both upper-cased
-- unless the rule is case-sensitive: $upper).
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
where list_bool_or(list_transform($values, lambda k: contains(case when $upper then upper(txt) else txt end, k)))
