-- selected_reports: every loaded report of the selected batches (the denominator `reports`).
-- Grain: one row per (source, report_id). Reads the temp table selected_batches. A view (a copy
-- into a temp table took a thread for itself); the narratives stay in the warehouse
-- (report_objects.sql reads them there, on every thread).
select
    r.source,
    r.report_id
from reports as r
semi join selected_batches as b on r.batch_id = b.batch_id
