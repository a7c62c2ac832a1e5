-- object_counts: total(o) and count(o, a) within each population, for every vocabulary object and
-- configured type, and the population's size (the share filter's denominator).
-- Grain: one row per (population, object, accident_type), objects without reports included with zeros.
-- Reads the temp tables object_cells, population_sizes, vocab_objects (object) and
-- type_priors (accident_type, position).
with

object_totals as (         -- grain: one row per (population, object) with at least one report
    select population, key_a as object, sum(n) as total
    from object_cells
    group by all
),

object_type_counts as (    -- grain: one row per (population, object, accident_type) with a report
    select c.population, c.key_a as object, tp.accident_type, sum(c.n) as count
    from object_cells as c
    join type_priors as tp on (c.tmask >> tp.position) & 1 = 1
    group by all
)

select
    ps.population,
    ps.position as population_position,
    v.object,
    tp.accident_type,
    tp.position,
    coalesce(c.count, 0)::bigint as count,
    coalesce(t.total, 0)::bigint as total,
    ps.reports::bigint as reports
from population_sizes as ps
cross join vocab_objects as v
cross join type_priors as tp
left join object_totals as t on t.population = ps.population and t.object = v.object
left join object_type_counts as c
  on c.population = ps.population and c.object = v.object and c.accident_type = tp.accident_type
