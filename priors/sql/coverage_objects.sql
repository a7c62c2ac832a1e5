-- coverage_objects: reports per vocabulary object in the selected inputs.
-- Grain: one row per vocabulary object (zero where no report maps to it).
select v.object, count(ro.report_id) as reports
from vocab_objects as v
left join report_objects as ro on ro.object = v.object
group by v.object
order by reports desc, v.object
