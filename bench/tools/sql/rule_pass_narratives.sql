-- The stored narratives, in memory, for bench.tools.rule_passes. Grain: one row per report.
create temp table narratives as
select narrative
from reports
where narrative is not null
