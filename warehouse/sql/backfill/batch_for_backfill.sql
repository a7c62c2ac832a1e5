-- The batch that loaded a file (by sha256), with what a backfill checks against.
-- Grain: at most one row (sha256 is unique).
select batch_id, source, profile, rows_loaded
from batches
where sha256 = $sha256
