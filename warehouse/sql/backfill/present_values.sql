-- How many of batch $batch_id's staged backfill rows carry each report field (non-null values).
-- Grain: one row. Reads backfill_values.
select count(age_years), count(sex), count(location), count(disposition), count(weight), count(stratum), count(psu)
from backfill_values
where batch_id = $batch_id
