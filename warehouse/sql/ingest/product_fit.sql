-- product_fit: do the batch's product fields look like the profile says (codes are numbers,
-- decoded labels are not)? Counts over the product values present (not absent) in the records
-- the reader accepted, in one scan and one unnest (the two lists side by side: the shorter one
-- padded with nulls, which count() leaves out). Grain: one row.
with

product_values as (        -- grain: one row per (accepted record, product position)
    select unnest(codes) as code, unnest(names) as name
    from classified
)

select
    count(code) as codes_present,
    count(try_cast(code as integer)) as codes_numeric,
    count(name) as names_present,
    count(try_cast(name as integer)) as names_numeric
from product_values
