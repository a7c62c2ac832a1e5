-- checked_raw: the raw text of the records that the checks refused (from the registered Arrow
-- table checked_raw_rows). Grain: one row per refused record.
create or replace temp table checked_raw as
select rec, raw
from checked_raw_rows
