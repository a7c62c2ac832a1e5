-- The batch that already loaded a file with this content ($sha256), if any. Grain: one row or none.
select batch_id, loaded_at, profile, coalesce(synthetic, false) as synthetic
from batches
where sha256 = $sha256
