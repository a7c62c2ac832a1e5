-- counts: the batch's accounting. Grain: one row.
select
    (select count(*) from classified) + (select count(*) from rejected_records) as rows_read,
    count(*) filter (where status = 'new') as rows_loaded,
    count(*) filter (where status = 'rejected') + (select count(*) from rejected_records) as rows_rejected,
    count(*) filter (where status = 'duplicate') as rows_duplicate,
    (select count(*) from record_lines) as records_scanned
from classified
