-- Reclassify: the scratch table `classified` of one loaded batch ($batch_id, $source), rebuilt from
-- what the warehouse keeps, with the columns insert_types.sql reads: report_id, status ('new': every
-- report of the batch is typed again) and f<position> per logical column. Brace placeholder
-- fields: per logical column `r.narrative as f<i>` (a rule on the report's one text column) or
-- `v.f<i>` (a kept rule column); pivots: per kept column
-- `max(value) filter (where "column" = $column_<i>) as f<i>`.
-- Grain: one row per report of the batch.
create or replace temp table classified as
with

pivoted as (               -- grain: one row per report of the batch with a kept value
    select rv.report_id, {pivots}
    from report_rule_values as rv
    join reports as r on r.source = rv.source and r.report_id = rv.report_id
    where r.batch_id = $batch_id and rv.source = $source
    group by rv.report_id
)

select r.report_id, 'new' as status, {fields}
from reports as r
left join pivoted as v on v.report_id = r.report_id
where r.batch_id = $batch_id and r.source = $source
