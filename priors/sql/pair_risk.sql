-- pair_risk: the published pair table (DESIGN §4), per population:
-- phi = (count + strength * prior) / (total + strength), where prior is the type's prior_mean
-- (laplace: strength = k*N, prior_mean = 1/N) or, when shrink_to_objects, the mean of the two
-- objects' smoothed single risks in the same population, or the pair's own prior where pair_row_priors
-- has one (--pair-smoothing hierarchical: priors.hierarchy); plus the national figures and the flag.
-- Grain: one row per (population, object_a, object_b, accident_type). Reads pair_counts, pair_priors
-- (population, accident_type, prior_mean, strength, shrink_to_objects), pair_row_priors (population,
-- object_a, object_b, accident_type, prior; empty unless hierarchical), object_risk and national_pairs.
-- $1 = the version has a survey design, $2 = min reports, $3 = min estimate, $4 = max cv.
-- The flag and its reason: the macros of unstable.sql (run first).
with

smoothed as (              -- grain: (population, object_a, object_b, accident_type)
    select
        c.*,
        ((c.count + p.strength * case when p.shrink_to_objects then coalesce(rp.prior, (ra.risk + rb.risk) / 2)
                                      else p.prior_mean end)
          / (c.total + p.strength))::double as phi,
        case when $1 then coalesce(n.national_reports, 0) end as national_reports,
        case when $1 then coalesce(n.national_estimate, 0.0) end as national_estimate,
        n.national_estimate_cv,
        case when $1 then coalesce(n.national_total, 0.0) end as national_total,
        n.national_total_cv,
        n.share_weighted,
        n.share_weighted_se
    from pair_counts as c
    join pair_priors as p on p.population = c.population and p.accident_type = c.accident_type
    join object_risk as ra on ra.population = c.population and ra.object = c.object_a and ra.accident_type = c.accident_type
    join object_risk as rb on rb.population = c.population and rb.object = c.object_b and rb.accident_type = c.accident_type
    left join pair_row_priors as rp
      on rp.population = c.population and rp.object_a = c.object_a and rp.object_b = c.object_b
     and rp.accident_type = c.accident_type
    left join national_pairs as n
      on n.population = c.population and n.key_a = c.object_a and n.key_b = c.object_b
     and n.accident_type = c.accident_type
)

select
    object_a,
    object_b,
    accident_type,
    count,
    total,
    phi,
    population,
    national_estimate,
    national_estimate_cv,
    national_total,
    national_total_cv,
    share_weighted,
    share_weighted_se,
    cpsc_unstable($1, national_reports, national_estimate, national_estimate_cv, $2, $3, $4) as unstable,
    cpsc_unstable_reason(national_reports, national_estimate, national_estimate_cv, $2, $3, $4) as unstable_reason
from smoothed
order by population_position, object_a, object_b, position
