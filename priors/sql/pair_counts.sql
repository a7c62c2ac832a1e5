-- pair_counts: total(o1, o2) and count(o1, o2, a) over reports that involve both objects
-- (object_a < object_b; a report with three objects gives three pairs).
-- Grain: one row per (object_a, object_b, accident_type) for every pair seen in at least one report.
-- Reads the temp tables report_objects and type_priors.
with

report_pairs as (          -- grain: one row per (source, report_id, object_a, object_b)
    select a.source, a.report_id, a.object as object_a, b.object as object_b
    from report_objects as a
    join report_objects as b
      on a.source = b.source and a.report_id = b.report_id and a.object < b.object
),

pair_totals as (           -- grain: one row per (object_a, object_b)
    select object_a, object_b, count(*) as total
    from report_pairs
    group by object_a, object_b
),

pair_type_counts as (      -- grain: one row per (object_a, object_b, accident_type) with a report
    select p.object_a, p.object_b, rt.accident_type, count(*) as count
    from report_pairs as p
    join report_types as rt on p.source = rt.source and p.report_id = rt.report_id
    semi join type_priors as tp on rt.accident_type = tp.accident_type
    group by p.object_a, p.object_b, rt.accident_type
)

select
    t.object_a,
    t.object_b,
    tp.accident_type,
    tp.position,
    coalesce(c.count, 0)::bigint as count,
    t.total::bigint as total
from pair_totals as t
cross join type_priors as tp
left join pair_type_counts as c
  on c.object_a = t.object_a and c.object_b = t.object_b and c.accident_type = tp.accident_type
