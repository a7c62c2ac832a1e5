-- report_types from a "keywords" rule: a rule column contains one of $values (upper-cased
-- unless the rule is case-sensitive: $upper).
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
where list_bool_or(list_transform($values, lambda k: contains(case when $upper then upper(txt) else txt end, k)))
