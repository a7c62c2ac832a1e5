-- pair_risk: the published pair table (DESIGN §4):
-- phi = (count + strength * prior) / (total + strength), where prior is the type's prior_mean
-- (laplace: strength = k*N, prior_mean = 1/N) or, when shrink_to_objects, the mean of the two
-- objects' smoothed single risks.
-- Grain: one row per (object_a, object_b, accident_type). Reads pair_counts, pair_priors
-- (accident_type, prior_mean, strength, shrink_to_objects) and object_risk.
select
    c.object_a,
    c.object_b,
    c.accident_type,
    c.count,
    c.total,
    ((c.count + p.strength * case when p.shrink_to_objects then (ra.risk + rb.risk) / 2 else p.prior_mean end)
      / (c.total + p.strength))::double as phi
from pair_counts as c
join pair_priors as p on p.accident_type = c.accident_type
join object_risk as ra on ra.object = c.object_a and ra.accident_type = c.accident_type
join object_risk as rb on rb.object = c.object_b and rb.accident_type = c.accident_type
order by c.object_a, c.object_b, c.position
