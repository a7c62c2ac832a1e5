-- good_lines: the physical line of each record that the CSV reader accepted.
-- Grain: one row per staged record; rec = its rowid in stage (file order among accepted records).
create or replace temp table good_lines as
select
    row_number() over (order by l.idx) - 1 as rec,
    l.line_no
from record_lines as l
anti join rejected_records as r on r.idx = l.idx
