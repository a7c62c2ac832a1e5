-- evaluation_reports: the reports that map to at least one object, each with a stable fold
-- (md5 of seed, source and report id: independent of load order). $1 = seed (text), $2 = folds.
-- Grain: one row per (source, report_id).
with mapped as (
    select distinct source, report_id
    from report_objects
)
select
    source,
    report_id,
    (row_number() over (order by source, report_id) - 1)::bigint as report_index,
    (md5_number(cast($1 as varchar) || ':' || source || ':' || report_id) % cast($2 as uhugeint))::integer as fold
from mapped
