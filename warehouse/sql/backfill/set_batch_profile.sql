-- Backfill: the batch now records the sha256 of the profile its fields were read with, and whether
-- its file is synthetic (the generator's marker column; null for batches loaded before that column).
update batches set profile_sha256 = $profile_sha256, synthetic = $synthetic where batch_id = $batch_id
