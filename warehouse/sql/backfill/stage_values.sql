-- Backfill: the report fields of batch $batch_id's reports, read from its file, appended to the
-- temp table backfill_values (created by create_values.sql) before anything is written.
-- Brace placeholder field_values: one expression per report field in the column order of
-- backfill_values (the field's fragment for a mapped field, null for one the profile does not map).
-- Grain: one row per report of the batch. Reads classified (kept by keep_batch_records.sql).
insert into backfill_values
select $batch_id, report_id, {field_values}
from classified
