-- input_types: the accident types that the selected reports carry, with how many reports carry each.
-- Grain: one row per accident_type. Reads the temp table selected_reports and the warehouse's report_types.
select
    rt.accident_type,
    count(*) as reports          -- a report carries a type once (the grain of report_types)
from report_types as rt
semi join selected_reports as sr on rt.source = sr.source and rt.report_id = sr.report_id
group by rt.accident_type
order by rt.accident_type
