-- coverage_products: the products of the selected reports that no vocabulary entry maps,
-- most frequent first. Grain: one row per (product_code, product_name).
-- Reads selected_reports, report_objects and vocabulary; $1 = how many rows.
with

unmapped_reports as (      -- grain: one row per selected report that maps to no object
    select s.source, s.report_id
    from selected_reports as s
    anti join report_objects as ro on ro.source = s.source and ro.report_id = s.report_id
)

select
    p.product_code,
    p.product_name,
    count(distinct (p.source, p.report_id)) as reports
from report_products as p
semi join unmapped_reports as u on u.source = p.source and u.report_id = p.report_id
group by p.product_code, p.product_name
order by reports desc, p.product_name, p.product_code
limit $1
