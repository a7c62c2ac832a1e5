-- object_counts: total(o) and count(o, a) for every vocabulary object and configured type.
-- Grain: one row per (object, accident_type), objects without reports included with zeros.
-- Reads the temp tables selected_reports, report_objects, vocab_objects (object) and
-- type_priors (accident_type, position, prior_mean, strength).
with

input_size as (            -- grain: one row: all loaded reports of the inputs
    select count(*) as reports
    from selected_reports
),

object_totals as (         -- grain: one row per object with at least one report
    select object, count(*) as total
    from report_objects
    group by object
),

object_type_counts as (    -- grain: one row per (object, accident_type) with at least one report
    select ro.object, rt.accident_type, count(*) as count
    from report_objects as ro
    join report_types as rt on ro.source = rt.source and ro.report_id = rt.report_id
    semi join type_priors as tp on rt.accident_type = tp.accident_type
    group by ro.object, rt.accident_type
)

select
    v.object,
    tp.accident_type,
    tp.position,
    coalesce(c.count, 0)::bigint as count,
    coalesce(t.total, 0)::bigint as total,
    i.reports::bigint as reports
from vocab_objects as v
cross join type_priors as tp
cross join input_size as i
left join object_totals as t on t.object = v.object
left join object_type_counts as c on c.object = v.object and c.accident_type = tp.accident_type
