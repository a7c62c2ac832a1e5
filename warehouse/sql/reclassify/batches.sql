-- The batches to reclassify: every batch, or those of $batch_ids (null = all), oldest first.
-- Grain: one row per batch.
select batch_id, source, profile, file, rows_loaded, rule_columns
from batches
where $batch_ids::integer[] is null or list_contains($batch_ids::integer[], batch_id)
order by batch_id
