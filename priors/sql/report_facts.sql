-- report_facts: per selected report, the populations it belongs to (bit p of pmask = population
-- at position p), the configured types it carries (bit t of tmask = type at position t) and, when
-- its weight, stratum and PSU are all valid, its design: weight w, stratum and PSU keys (strata
-- are per source; PSUs are nested in strata; both keys are 64-bit hashes, so that the cells group
-- on integers), and whether it maps to an object. Reports without a valid design have w null:
-- they count in the unweighted figures only.
-- Grain: one row per (source, report_id). Reads the warehouse's reports (of selected_batches),
-- report_types, report_objects, populations
-- (population, position, locations, age_min, age_max, sexes) and type_priors (accident_type, position).
with

population_list as (       -- grain: one row: every population as a struct
    select list(struct_pack(position := position, locations := locations, age_min := age_min,
                            age_max := age_max, sexes := sexes)) as pops
    from populations
),

type_bits as (             -- grain: one row per typed report (of any batch: the left join below selects)
    select rt.source, rt.report_id, bit_or(1::bigint << tp.position) as tmask
    from report_types as rt
    join type_priors as tp on tp.accident_type = rt.accident_type
    group by rt.source, rt.report_id
)

select
    s.source,
    s.report_id,
    list_sum(list_transform(pl.pops, lambda p:
        case when (p.locations is null or list_contains(p.locations, s.location))
               and (p.sexes is null or list_contains(p.sexes, s.sex))
               and (p.age_min is null or s.age_years >= p.age_min)
               and (p.age_max is null or s.age_years < p.age_max)
             then 1::bigint << p.position else 0::bigint end))::bigint as pmask,
    coalesce(t.tmask, 0)::bigint as tmask,
    case when s.weight > 0 and isfinite(s.weight) and s.stratum is not null and s.psu is not null
         then s.weight end as w,
    hash(s.source, s.stratum) as stratum_key,
    hash(s.source, s.stratum, s.psu) as psu_key,
    exists (select 1 from report_objects as ro where ro.source = s.source and ro.report_id = s.report_id) as is_mapped
from reports as s
semi join selected_batches as b on s.batch_id = b.batch_id
cross join population_list as pl
left join type_bits as t on t.source = s.source and t.report_id = s.report_id
