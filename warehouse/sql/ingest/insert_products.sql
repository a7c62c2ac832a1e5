-- report_products: the products of the batch's new reports, by position; codes recovered from
-- labels (and labels from codes) through the temp table product_codes when a code table was given.
-- Grain: one row per (source, report_id, position) with a product present.
insert into report_products (source, report_id, position, product_code, product_name)
with

positions as (             -- grain: one row per (new report, product position)
    select report_id, codes, names, unnest(range(1, greatest(len(codes), len(names)) + 1)) as position
    from classified
    where status = 'new'
),

present as (               -- grain: one row per (new report, position) that names a product
    select report_id, position, codes[position] as code_text, names[position] as name_text
    from positions
    where codes[position] is not null or names[position] is not null
),

label_codes as (          -- grain: one row per label; a label under two codes takes the lowest
    select upper(label) as label_key, min(code) as code
    from product_codes
    group by upper(label)
)

select
    $source,
    p.report_id,
    p.position::smallint,
    coalesce(try_cast(p.code_text as integer), by_label.code) as product_code,
    coalesce(p.name_text, by_code.label) as product_name
from present as p
left join product_codes as by_code on by_code.code = try_cast(p.code_text as integer)
left join label_codes as by_label on by_label.label_key = upper(p.name_text)
