-- Where the records that the checks refused start in the file. Grain: one row per refused record.
select rec, byte_pos
from classified
where status = 'rejected' and byte_pos is not null
order by rec
