-- load the batches table's key indexes (PRIMARY KEY batch_id, UNIQUE sha256), which reads never touch:
-- an insert of one copied row under new keys, inside a transaction that verify_warehouse rolls back
INSERT INTO batches
SELECT * REPLACE ((SELECT max(batch_id) FROM batches) + 1 AS batch_id, sha256 || '-verify' AS sha256)
FROM batches
LIMIT 1;
