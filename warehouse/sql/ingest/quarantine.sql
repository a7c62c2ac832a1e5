-- quarantine: the batch's rejected records: those the CSV reader refused and those the checks
-- refused (their raw rows, read back from the file, in checked_raw).
-- Grain: one row per rejected record.
insert into quarantine (batch_id, file, line_no, raw, reason)
select $batch_id, $file, line_no, raw, reason
from rejected_records
union all
select $batch_id, $file, c.line_no, coalesce(w.raw, ''), c.reason
from classified as c
left join checked_raw as w on w.rec = c.rec
where c.status = 'rejected'
