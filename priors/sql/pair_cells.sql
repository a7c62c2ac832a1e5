-- pair_cells: as object_cells, for pairs of objects of one report (key_a < key_b; a report with
-- three objects gives three pairs).
-- Grain: one row per (population, key_a = object_a, key_b = object_b, tmask, psu_key).
-- Reads report_objects, report_facts and populations.
with

report_pairs as (          -- grain: one row per (source, report_id, object_a, object_b)
    select a.source, a.report_id, a.object as object_a, b.object as object_b
    from report_objects as a
    join report_objects as b
      on a.source = b.source and a.report_id = b.report_id and a.object < b.object
)

select
    p.population,
    rp.object_a as key_a,
    rp.object_b as key_b,
    f.tmask,
    f.stratum_key,
    f.psu_key,
    count(*)::bigint as n,
    count(f.w)::bigint as n_design,
    sum(f.w) as wsum
from report_pairs as rp
join report_facts as f on f.source = rp.source and f.report_id = rp.report_id
join populations as p on (f.pmask >> p.position) & 1 = 1
group by all
