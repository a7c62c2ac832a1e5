-- evaluation_types: the configured accident types of each evaluated report, as type positions.
-- Grain: one row per (report_index, accident_type). Reads evaluation_reports, report_types, type_priors.
select e.report_index, tp.position::bigint as type_index
from report_types as rt
join evaluation_reports as e on e.source = rt.source and e.report_id = rt.report_id
join type_priors as tp on tp.accident_type = rt.accident_type
