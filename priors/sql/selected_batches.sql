-- selected_batches: the warehouse batches that feed one prior build.
-- Grain: one row per batch. $1 = list of batch ids or NULL (all), $2 = list of sources or NULL (all).
select
    batch_id,
    source,
    profile,
    profile_sha256,            -- null for batches loaded before profiles were hashed (see ingest --backfill)
    file,
    sha256,
    rows_loaded,
    coalesce(synthetic, false) as synthetic   -- a generated file (warehouse.synthetic); null (older batches) = real
from batches
where ($1 is null or list_contains($1, batch_id))
  and ($2 is null or list_contains($2, source))
order by batch_id
