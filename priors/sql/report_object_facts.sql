-- report_object_facts: report_objects with the facts of their report (report_facts), joined once
-- on the (source, report_id) text key; report_key = the report's rowid in report_facts (a dense
-- integer, exact: report_facts has one row per report), so that object_cells groups these rows
-- and pair_cells self-joins them on an integer instead of joining the text keys twice more.
-- Grain: one row per (source, report_id, object) of a report in report_facts.
-- Reads report_objects and report_facts.
select
    f.rowid as report_key,
    ro.object,
    f.pmask,
    f.tmask,
    f.stratum_key,
    f.psu_key,
    f.w
from report_objects as ro
join report_facts as f on f.source = ro.source and f.report_id = ro.report_id
