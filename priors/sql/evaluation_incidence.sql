-- evaluation_incidence: which objects each evaluated report involves, objects as dense indexes
-- (0-based, in name order). Grain: one row per (report_index, object).
-- Reads evaluation_reports and report_objects.
select
    e.report_index,
    (dense_rank() over (order by ro.object) - 1)::bigint as object_index,
    ro.object
from report_objects as ro
join evaluation_reports as e on e.source = ro.source and e.report_id = ro.report_id
order by e.report_index, ro.object
