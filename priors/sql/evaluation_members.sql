-- evaluation_members: whether each evaluated report belongs to the population at position $1 of
-- the temp table populations. Grain: one row per report_index, in order. Reads evaluation_reports
-- and report_facts.
select (f.pmask >> $1) & 1 = 1 as member
from evaluation_reports as e
join report_facts as f on f.source = e.source and f.report_id = e.report_id
order by e.report_index
