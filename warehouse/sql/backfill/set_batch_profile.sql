-- Backfill: the batch now records the sha256 of the profile its fields were read with.
update batches set profile_sha256 = $profile_sha256 where batch_id = $batch_id
