-- The number of product rows of batch $batch_id's reports. Grain: one row.
select count(*)
from report_products as p
join reports as r on r.source = p.source and r.report_id = p.report_id
where r.batch_id = $batch_id
