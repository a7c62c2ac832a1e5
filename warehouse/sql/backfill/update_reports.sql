-- Backfill: set the report fields of the backfilled batches' reports from backfill_values. Nothing
-- else of a report changes; no row is added or removed.
-- Grain: one row per (source, report_id) of the batches.
update reports
set age_years = v.age_years, sex = v.sex, location = v.location, disposition = v.disposition,
    weight = v.weight, stratum = v.stratum, psu = v.psu
from backfill_values as v
where reports.batch_id = v.batch_id and reports.report_id = v.report_id
