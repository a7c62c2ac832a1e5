-- object_risk: the published object table (DESIGN §4): share filter and smoothing
-- risk = (count + strength * prior_mean) / (total + strength); Laplace is strength = k*N, prior_mean = 1/N.
-- Grain: one row per (object, accident_type). Reads object_counts and type_priors; $1 = min_share.
with

shares as (                -- grain: (object, accident_type)
    select
        c.*,
        tp.prior_mean,
        tp.strength,
        case when c.reports > 0 then c.total / c.reports else 0.0 end as share
    from object_counts as c
    join type_priors as tp on tp.accident_type = c.accident_type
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
    end as exclusion_reason
from shares
order by object, position
