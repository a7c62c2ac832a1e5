-- synthetic_products: one to three products per report, codes drawn from the list $2 with a
-- skewed (squared-uniform) popularity, as in NEISS where a few products dominate.
-- Grain: one row per (report, position).
insert into report_products (source, report_id, position, product_code, product_name)
with positions as (
    select i, pos
    from range($1) as t(i)
    cross join range(1, 4) as p(pos)
    where pos = 1 or hash(i, pos) % 10 < (case when pos = 2 then 3 else 1 end)
),
drawn as (
    select i, pos, (hash(i, pos, 'code') % 1000000) / 1000000.0 as u
    from positions
)
select distinct on (i, code) 'bench', 'b' || i, pos, code, null
from (select i, pos, $2[1 + floor(u * u * len($2))::integer] as code from drawn)
