-- One batch by id ($batch_id) with its counts. Grain: one row or none.
select batch_id, source, profile, file, rows_loaded, rows_rejected
from batches
where batch_id = $batch_id
