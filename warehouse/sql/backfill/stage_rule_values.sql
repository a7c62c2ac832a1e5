-- Backfill: the kept rule columns of batch $batch_id's records (the scratch table classified, already
-- narrowed to the batch's reports) into backfill_rule_values. Brace placeholder values: the list of
-- those columns' staged values (f<position>), in the order of $columns. $source.
-- Grain: one row per (report, kept column) with a non-empty value.
insert into backfill_rule_values
with

kept as (                  -- grain: one row per (report, kept column)
    select report_id, unnest($columns::varchar[]) as "column", unnest([{values}]::varchar[]) as value
    from classified
)

select $batch_id, $source, report_id, "column", value
from kept
where value is not null and trim(value) <> ''
