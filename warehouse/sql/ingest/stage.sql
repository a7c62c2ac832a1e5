-- rec: the profile's view of each record that DuckDB's CSV reader accepts (every field read as
-- VARCHAR, only the columns the profile uses kept, one column each: "f1", "f2", ... in the order of
-- the profile's logical columns, so a later statement reads only the fields it uses). Records with the wrong number of fields or
-- broken quoting go to the reject table csv_rejects instead.
-- Grain: one row per accepted data record, in file order (rowid = its index among them).
-- Brace placeholders: expressions over quoted column names only (field_columns: one
-- `<header column or null>::varchar as "f<n>"` per logical column); values are bound:
-- $path, $columns (header -> 'VARCHAR'), $delim, $quote.
create or replace temp table rec as
select
    {id_expr}::varchar                       as raw_id,
    {date_expr}::varchar                     as raw_date,
    {field_columns}                          -- the profile's columns: <expr>::varchar as "f<position>"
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
