-- national: the survey-weighted figures of DESIGN §1b for every domain of the temp view `cells`
-- (object_cells or pair_cells): a domain is (population, key_a, key_b) for totals and, with a type,
-- (population, key_a, key_b, accident_type) for estimates and weighted shares. Only reports with a
-- valid design count. Variance: with-replacement Taylor linearisation, PSUs nested in strata
-- (R survey::svydesign(ids=~PSU, strata=~Stratum, weights=~Weight, nest=TRUE)):
-- v = Σ_h n_h/(n_h−1) Σ_i (z_hi − z̄_h)², over all n_h PSUs of the stratum (a PSU without a domain
-- report has z_hi = 0); a stratum with one PSU contributes 0. Shares Ŝ = Ŷ_oa / Ŷ_o linearised as
-- z_hi = Σ w (1[a] − Ŝ) over the PSU's domain reports, divided by Ŷ_o².
-- Grain: one row per (population, key_a, key_b, accident_type) with at least one weighted report of
-- the untyped domain. Reads cells, type_priors and design_strata.
with

psu_domain as (            -- grain: (population, key_a, key_b, psu_key): the untyped domain's PSU totals
    select population, key_a, key_b, stratum_key, psu_key, sum(wsum) as y_o
    from cells
    where n_design > 0
    group by all
),

psu_typed as (             -- grain: (population, key_a, key_b, accident_type, psu_key)
    select c.population, c.key_a, c.key_b, tp.accident_type, c.psu_key,
           sum(c.wsum) as y_oa, sum(c.n_design) as n_oa
    from cells as c
    join type_priors as tp on (c.tmask >> tp.position) & 1 = 1
    where c.n_design > 0
    group by all
),

psu_rows as (              -- grain: (population, key_a, key_b, accident_type, psu_key) with a domain report
    select d.population, d.key_a, d.key_b, tp.accident_type, d.stratum_key, d.psu_key, d.y_o,
           coalesce(t.y_oa, 0.0) as y_oa, coalesce(t.n_oa, 0) as n_oa
    from psu_domain as d
    cross join type_priors as tp
    left join psu_typed as t
      on t.population = d.population and t.key_a = d.key_a and t.key_b = d.key_b
     and t.accident_type = tp.accident_type and t.psu_key = d.psu_key
),

domain_totals as (         -- grain: (population, key_a, key_b, accident_type)
    select population, key_a, key_b, accident_type,
           sum(y_o) as total_o, sum(y_oa) as total_oa, sum(n_oa)::bigint as n_oa,
           sum(y_oa) / sum(y_o) as share
    from psu_rows
    group by all
),

psu_z as (                 -- grain: as psu_rows; the three linearised variables
    select r.population, r.key_a, r.key_b, r.accident_type, r.stratum_key,
           r.y_o as z_o, r.y_oa as z_oa, r.y_oa - t.share * r.y_o as z_s
    from psu_rows as r
    join domain_totals as t using (population, key_a, key_b, accident_type)
),

stratum_means as (         -- grain: (domain, type, stratum) with a domain report; means over all n_h PSUs
    select z.population, z.key_a, z.key_b, z.accident_type, z.stratum_key, s.n_h, count(*) as m_h,
           sum(z.z_o) / s.n_h as mean_o, sum(z.z_oa) / s.n_h as mean_oa, sum(z.z_s) / s.n_h as mean_s
    from psu_z as z
    join design_strata as s on s.stratum_key = z.stratum_key
    group by z.population, z.key_a, z.key_b, z.accident_type, z.stratum_key, s.n_h
),

stratum_var as (           -- grain: as stratum_means; two-pass sums of squares, zero PSUs included
    select m.population, m.key_a, m.key_b, m.accident_type,
           case when m.n_h > 1 then m.n_h / (m.n_h - 1) else 0 end as factor,
           sum((z.z_o - m.mean_o) ^ 2) + (m.n_h - m.m_h) * m.mean_o ^ 2 as ss_o,
           sum((z.z_oa - m.mean_oa) ^ 2) + (m.n_h - m.m_h) * m.mean_oa ^ 2 as ss_oa,
           sum((z.z_s - m.mean_s) ^ 2) + (m.n_h - m.m_h) * m.mean_s ^ 2 as ss_s
    from psu_z as z
    join stratum_means as m using (population, key_a, key_b, accident_type, stratum_key)
    group by m.population, m.key_a, m.key_b, m.accident_type, m.stratum_key, m.n_h, m.m_h,
             m.mean_o, m.mean_oa, m.mean_s
),

domain_var as (            -- grain: (population, key_a, key_b, accident_type)
    select population, key_a, key_b, accident_type,
           sum(factor * ss_o) as var_o, sum(factor * ss_oa) as var_oa, sum(factor * ss_s) as var_s
    from stratum_var
    group by all
)

select
    t.population,
    t.key_a,
    t.key_b,
    t.accident_type,
    t.n_oa as national_reports,
    t.total_oa::double as national_estimate,
    case when t.total_oa > 0 then sqrt(greatest(v.var_oa, 0)) / t.total_oa end::double as national_estimate_cv,
    t.total_o::double as national_total,
    case when t.total_o > 0 then sqrt(greatest(v.var_o, 0)) / t.total_o end::double as national_total_cv,
    t.share::double as share_weighted,
    (sqrt(greatest(v.var_s, 0)) / t.total_o)::double as share_weighted_se
from domain_totals as t
join domain_var as v using (population, key_a, key_b, accident_type)
