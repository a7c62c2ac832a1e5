-- The number of quarantined rows of batch $batch_id. Grain: one row.
select count(*) from quarantine where batch_id = $batch_id
