-- Reclassify: batch $batch_id is now typed by profile $profile (name or path) with sha256
-- $profile_sha256 (the lineage a prior version's id hashes).
update batches set profile = $profile, profile_sha256 = $profile_sha256 where batch_id = $batch_id
