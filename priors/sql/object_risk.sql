-- object_risk: the published object table (DESIGN §4), per population: share filter and smoothing
-- risk = (count + strength * prior_mean) / (total + strength) (Laplace: strength = k*N, prior_mean = 1/N;
-- empirical-Bayes populations other than `all`: prior_mean = the `all` population's risk of the object),
-- plus the national figures and CPSC's unstable flag on the typed domain.
-- Grain: one row per (population, object, accident_type). Reads object_counts, object_priors
-- (population, object, accident_type, prior_mean, strength) and national_objects (national.sql).
-- $1 = min_share, $2 = the version has a survey design, $3 = min reports, $4 = min estimate, $5 = max cv.
-- The flag and its reason: the macros of unstable.sql (run first).
with

shares as (                -- grain: (population, object, accident_type)
    select
        c.*,
        op.prior_mean,
        op.strength,
        case when c.reports > 0 then c.total / c.reports else 0.0 end as share
    from object_counts as c
    join object_priors as op using (population, object, accident_type)
),

flagged as (               -- grain: (population, object, accident_type); national figures, 0 where no weighted report
    select
        s.*,
        case when $2 then coalesce(n.national_reports, 0) end as national_reports,
        case when $2 then coalesce(n.national_estimate, 0.0) end as national_estimate,
        n.national_estimate_cv,
        case when $2 then coalesce(n.national_total, 0.0) end as national_total,
        n.national_total_cv,
        n.share_weighted,
        n.share_weighted_se
    from shares as s
    left join national_objects as n
      on n.population = s.population and n.key_a = s.object and n.accident_type = s.accident_type
)

select
    object,
    accident_type,
    count,
    total,
    share::double as share,
    case when total > 0 then count / total end::double as risk_raw,
    ((count + strength * prior_mean) / (total + strength))::double as risk,
    (total = 0 or share < $1) as excluded,
    case
        when total = 0 then 'no reports'
        when share < $1 then printf('share %.6f below min_share %s', share, $1::varchar)
    end as exclusion_reason,
    population,
    national_estimate,
    national_estimate_cv,
    national_total,
    national_total_cv,
    share_weighted,
    share_weighted_se,
    cpsc_unstable($2, national_reports, national_estimate, national_estimate_cv, $3, $4, $5) as unstable,
    cpsc_unstable_reason(national_reports, national_estimate, national_estimate_cv, $3, $4, $5) as unstable_reason
from flagged
order by population_position, object, position
