-- design_strata: the survey design of the version's inputs (DESIGN §1b): every (stratum, PSU) seen
-- among the selected reports with a valid design, n_h = the stratum's number of PSUs.
-- Grain: one row per stratum_key. Reads report_facts.
select stratum_key, count(distinct psu_key)::bigint as n_h
from report_facts
where w is not null
group by stratum_key
