-- product_fit: do the batch's product fields look like the profile says (codes are numbers,
-- decoded labels are not)? Counts over the product values present (not absent) in the records
-- the reader accepted. Grain: one row.
with

code_values as (           -- grain: one row per product code present
    select unnest(codes) as value
    from classified
),

name_values as (           -- grain: one row per product name present
    select unnest(names) as value
    from classified
)

select
    (select count(value) from code_values) as codes_present,
    (select count(value) from code_values where try_cast(value as integer) is not null) as codes_numeric,
    (select count(value) from name_values) as names_present,
    (select count(value) from name_values where try_cast(value as integer) is not null) as names_numeric
