-- products_without_code: the batch's product rows that carry no numeric code. Grain: one row.
select count(*)
from report_products as p
join reports as r on r.source = p.source and r.report_id = p.report_id
where r.batch_id = $batch_id and p.product_code is null
