-- Backfill: remove the kept rule values of batch $batch_id's reports (insert_rule_values.sql then
-- puts those staged for it). Grain: none (a delete).
delete from report_rule_values as v
using reports as r
where r.batch_id = $batch_id and v.source = r.source and v.report_id = r.report_id
