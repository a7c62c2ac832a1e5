-- product_codes: the PROD entries of the official NEISS_FMT table, "464 - KNIVES, ..." -> label.
-- Grain: one row per product code. $path.
create or replace temp table product_codes as
select
    try_cast(trim("Starting value for format") as integer) as code,
    trim(regexp_replace("Format value label", '^\s*[0-9]+\s*-\s*', '')) as label
from read_csv($path, all_varchar = true, header = true)
where trim("Format name") = 'PROD'
  and try_cast(trim("Starting value for format") as integer) is not null
