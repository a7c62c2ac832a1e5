-- synthetic_reports: $1 deterministic reports (ids 'b0'...) for timing the priors, one batch.
-- Grain: one row per report.
insert into reports (source, report_id, batch_id, line_no, report_date, narrative)
select 'bench', 'b' || i, 1, i + 2, null, null
from range($1) as t(i)
