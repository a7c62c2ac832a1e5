-- Backfill: the batch's per-field tallies are replaced (insert_batch_field.sql writes the new ones).
delete from batch_fields where batch_id = $batch_id
