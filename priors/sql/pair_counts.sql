-- pair_counts: total(o1, o2) and count(o1, o2, a) within each population, over reports that involve
-- both objects (object_a < object_b; a report with three objects gives three pairs).
-- Grain: one row per (population, object_a, object_b, accident_type) for every pair seen in at least
-- one report of the population. Reads the temp tables pair_cells, population_sizes and type_priors.
with

pair_totals as (           -- grain: one row per (population, object_a, object_b)
    select population, key_a as object_a, key_b as object_b, sum(n) as total
    from pair_cells
    group by all
),

pair_type_counts as (      -- grain: one row per (population, object_a, object_b, accident_type) with a report
    select c.population, c.key_a as object_a, c.key_b as object_b, tp.accident_type, sum(c.n) as count
    from pair_cells as c
    join type_priors as tp on (c.tmask >> tp.position) & 1 = 1
    group by all
)

select
    t.population,
    ps.position as population_position,
    t.object_a,
    t.object_b,
    tp.accident_type,
    tp.position,
    coalesce(c.count, 0)::bigint as count,
    t.total::bigint as total
from pair_totals as t
join population_sizes as ps on ps.population = t.population
cross join type_priors as tp
left join pair_type_counts as c
  on c.population = t.population and c.object_a = t.object_a and c.object_b = t.object_b
 and c.accident_type = tp.accident_type
