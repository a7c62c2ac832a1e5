-- How many of batch $batch_id's reports carry each report field (non-null values).
-- Grain: one row.
select count(age_years), count(sex), count(location), count(disposition), count(weight), count(stratum),
       count(psu), count(*)
from reports
where batch_id = $batch_id
