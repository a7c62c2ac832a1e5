-- selected_reports: every loaded report of the selected batches (the denominator `reports`), with
-- the fields that populations filter on and the survey design (DESIGN §1b).
-- Grain: one row per (source, report_id). Reads the temp table selected_batches.
select
    r.source,
    r.report_id,
    r.narrative,
    r.age_years,
    r.sex,
    r.location,
    r.weight,
    r.stratum,
    r.psu
from reports as r
semi join selected_batches as b on r.batch_id = b.batch_id
