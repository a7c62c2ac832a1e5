-- population_sizes: per population, its selected reports (the share filter's denominator), those
-- that map to an object, and those left out of the national figures (no valid weight/stratum/PSU).
-- Grain: one row per population. Reads populations, report_facts and report_objects.
with

mapped as (                -- grain: one row per mapped report
    select distinct source, report_id
    from report_objects
),

facts as (                 -- grain: one row per selected report, whether it maps
    select f.pmask, f.w, m.report_id is not null as is_mapped
    from report_facts as f
    left join mapped as m on m.source = f.source and m.report_id = f.report_id
)

select
    p.population,
    p.position,
    count(f.pmask)::bigint as reports,
    count(f.pmask) filter (where f.is_mapped)::bigint as mapped_reports,
    count(f.pmask) filter (where f.w is null)::bigint as without_design,
    count(f.pmask) filter (where f.w is null and f.is_mapped)::bigint as mapped_without_design
from populations as p
left join facts as f on (f.pmask >> p.position) & 1 = 1
group by p.population, p.position
order by p.position
