-- quarantine: the batch's rejected records, from the CSV reader and from the checks; the raw row
-- of a checked record is rebuilt from its fields (the brace placeholder: the quoted column names).
-- Grain: one row per rejected record.
insert into quarantine (batch_id, file, line_no, raw, reason)
select $batch_id, $file, line_no, raw, reason
from rejected_records
union all
select
    $batch_id,
    $file,
    c.line_no,
    array_to_string(list_transform([{fields}]::varchar[], lambda v: case
        when v is null then ''
        when $quote <> '' and (contains(v, $delim) or contains(v, $quote) or contains(v, chr(10)))
            then $quote || replace(v, $quote, $quote || $quote) || $quote
        else v end), $delim),
    c.reason
from classified as c
join stage as s on s.rowid = c.rec
where c.status = 'rejected'
