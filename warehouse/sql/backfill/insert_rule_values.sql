-- Backfill: the kept rule values staged for batch $batch_id into report_rule_values.
-- Grain: one row per (report, kept column) with a value.
insert into report_rule_values (source, report_id, "column", value)
select source, report_id, "column", value
from backfill_rule_values
where batch_id = $batch_id
