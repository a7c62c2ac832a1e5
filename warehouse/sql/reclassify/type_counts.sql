-- Reports per accident type of batch $batch_id. Grain: one row per type.
select t.accident_type, count(*)
from report_types as t
join reports as r on r.source = t.source and r.report_id = t.report_id
where r.batch_id = $batch_id
group by t.accident_type
order by t.accident_type
