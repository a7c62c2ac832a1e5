-- The number of reports of batch $batch_id. Grain: one row.
select count(*) from reports where batch_id = $batch_id
