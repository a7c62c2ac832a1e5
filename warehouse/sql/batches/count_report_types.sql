-- The number of accident-type rows of batch $batch_id's reports. Grain: one row.
select count(*)
from report_types as t
join reports as r on r.source = t.source and r.report_id = t.report_id
where r.batch_id = $batch_id
