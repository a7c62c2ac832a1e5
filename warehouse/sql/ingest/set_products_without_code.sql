-- The batch's count of product rows without a numeric code.
update batches
set products_without_code = $n
where batch_id = $batch_id
