-- object_cells: the finest grain every object figure is summed from: per population, object, set
-- of types (tmask) and PSU, the reports (n), those with a valid design (n_design) and their
-- summed weight (wsum, null without design). key_b is '' (object rows; pair rows use it).
-- Grain: one row per (population, key_a = object, key_b, tmask, psu_key).
-- Reads report_objects, report_facts and populations.
select
    p.population,
    ro.object as key_a,
    '' as key_b,
    f.tmask,
    f.stratum_key,
    f.psu_key,
    count(*)::bigint as n,
    count(f.w)::bigint as n_design,
    sum(f.w) as wsum
from report_objects as ro
join report_facts as f on f.source = ro.source and f.report_id = ro.report_id
join populations as p on (f.pmask >> p.position) & 1 = 1
group by all
