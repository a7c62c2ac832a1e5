-- synthetic_types: each report gets each of the types $1 with a rate that depends on its first
-- product code (so that objects differ). Grain: one row per (report, accident_type).
insert into report_types (source, report_id, accident_type, rule)
select p.source, p.report_id, t.accident_type, 'synthetic'
from report_products as p
cross join (select unnest($1) as accident_type) as t
where p.position = 1
  and hash(p.report_id, t.accident_type) % 1000 < (hash(p.product_code, t.accident_type) % 600)
