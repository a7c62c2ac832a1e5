-- quarantine: the batch's rejected records: those the CSV reader refused and those the checks
-- refused (their raw rows, read back from the file, in checked_raw; their lines in good_lines,
-- rowid + 2 where the scan did not place them).
-- Grain: one row per rejected record.
insert into quarantine (batch_id, file, line_no, raw, reason)
select $batch_id, $file, line_no, raw, reason
from rejected_records
union all
select $batch_id, $file, coalesce(g.line_no, c.rowid + 2), coalesce(w.raw, ''), c.reason
from classified as c
left join good_lines as g on g.rec = c.rowid
left join checked_raw as w on w.rec = c.rowid
where c.status = 'rejected'
