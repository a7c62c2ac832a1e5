-- pair_cells: as object_cells, for pairs of objects of one report (key_a < key_b; a report with
-- three objects gives three pairs).
-- Grain: one row per (population, key_a = object_a, key_b = object_b, tmask, psu_key).
-- Reads report_object_facts (report_objects with their report's facts) and populations.
with

report_pairs as (          -- grain: one row per (report, object_a, object_b), with the report's facts
    select a.object as object_a, b.object as object_b, a.tmask, a.pmask, a.stratum_key, a.psu_key, a.w
    from report_object_facts as a
    join report_object_facts as b on a.report_key = b.report_key and a.object < b.object
)

select
    p.population,
    rp.object_a as key_a,
    rp.object_b as key_b,
    rp.tmask,
    rp.stratum_key,
    rp.psu_key,
    count(*)::bigint as n,
    count(rp.w)::bigint as n_design,
    sum(rp.w) as wsum
from report_pairs as rp
join populations as p on (rp.pmask >> p.position) & 1 = 1
group by all
