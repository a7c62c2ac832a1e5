-- Where the records that the checks refused start in the file (rec = the record's rowid in
-- classified; byte_pos from good_lines). Grain: one row per refused record with a known start.
select c.rowid as rec, g.byte_pos
from classified as c
join good_lines as g on g.rec = c.rowid
where c.status = 'rejected' and g.byte_pos is not null
order by rec
