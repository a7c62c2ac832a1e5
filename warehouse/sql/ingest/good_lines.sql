-- good_lines: where each record that the CSV reader accepted starts, and on which physical line.
-- Grain: one row per accepted record; rec = its rowid in rec (file order among accepted records).
create or replace temp table good_lines as
select
    row_number() over (order by l.idx) - 1 as rec,
    l.byte_pos,
    l.line_no
from record_lines as l
anti join rejected_records as r on r.idx = l.idx
