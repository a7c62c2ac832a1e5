-- stage: the file's records as DuckDB's CSV reader accepts them, every field VARCHAR.
-- Grain: one row per well-formed data record, in file order (rowid = its index among them).
-- Records with the wrong number of fields or broken quoting go to the reject table csv_rejects.
-- $path, $columns (header -> 'VARCHAR'), $delim, $quote.
create or replace temp table stage as
select *
from read_csv(
    $path,
    columns = $columns,
    auto_detect = false,
    header = true,
    delim = $delim,
    quote = $quote,
    escape = $quote,
    strict_mode = true,
    ignore_errors = true,
    store_rejects = true,
    rejects_table = 'csv_rejects',
    rejects_scan = 'csv_reject_scans',
    max_line_size = 16777216
)
