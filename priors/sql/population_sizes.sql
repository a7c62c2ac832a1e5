-- population_sizes: per population, its selected reports (the share filter's denominator), those
-- that map to an object, and those left out of the national figures (no valid weight/stratum/PSU).
-- Grain: one row per population. Reads populations and report_facts.
with

masks as (                 -- grain: one row per (pmask, mapped, has design): few rows
    select pmask, is_mapped, w is null as without_design, count(*) as n
    from report_facts
    group by all
)

select
    p.population,
    p.position,
    coalesce(sum(m.n), 0)::bigint as reports,
    coalesce(sum(m.n) filter (where m.is_mapped), 0)::bigint as mapped_reports,
    coalesce(sum(m.n) filter (where m.without_design), 0)::bigint as without_design,
    coalesce(sum(m.n) filter (where m.without_design and m.is_mapped), 0)::bigint as mapped_without_design
from populations as p
left join masks as m on (m.pmask >> p.position) & 1 = 1
group by p.population, p.position
order by p.position
