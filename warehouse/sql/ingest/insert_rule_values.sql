-- report_rule_values of the batch's new reports: the raw values of the rule columns that the
-- reports table does not keep. Brace placeholder values (in braces below): the list of those
-- columns' staged values (f<position>), in the order of $columns (their logical names). $source.
-- Grain: one row per (new report, kept column) with a non-empty value.
insert into report_rule_values (source, report_id, "column", value)
with

kept as (                  -- grain: one row per (new report, kept column)
    select report_id, unnest($columns::varchar[]) as "column", unnest([{values}]::varchar[]) as value
    from classified
    where status = 'new'
)

select $source, report_id, "column", value
from kept
where value is not null and trim(value) <> ''
