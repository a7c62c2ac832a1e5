-- classified: every data record that DuckDB's CSV reader accepts, read from the file, checked and
-- classified as new or rejected (duplicates are marked next, by classify_duplicates.sql). The
-- reader's refusals go to its reject table csv_rejects (rejected_records.sql reads them next).
-- Grain: one row per accepted record, in file order: its rowid is its index among them (the `rec`
-- of good_lines, which gives its physical line). Of the columns the profile uses ("f1", "f2", ...
-- in the order of its logical columns), one column each is kept for those that later statements
-- read, so a later statement reads only the fields it uses. Read and checked in one statement: the text is materialised once.
-- Rejected: a missing report id, a missing (when required) or unparseable date, a product code
-- that is not a number. Duplicate: a report id seen earlier in this file or already in the
-- warehouse for this source (each duplicate record counts once). Only the record's own fields are
-- read here, so the chain is one pass (no self-join that would materialise the fields twice).
-- Bound: $path, $columns (header -> 'VARCHAR'), $delim, $quote (the file and its dialect),
-- $date_formats, $date_required, $absent (upper-cased values that mean "no product").
-- Brace placeholders (identifiers only): id_expr, date_expr (a header column, or an expression
-- over them), field_columns_csv (`<header column or null>::varchar as "f<n>"` per logical
-- column), codes / names (a list literal, per product position
-- `case when list_contains($absent, upper(trim(<its staged column>))) then null else trim(...) end`,
-- null for a position without that column; `[]` when no position has one), bad_code (the first
-- code in `codes` that is not a number: a coalesce of one test per position with a code column,
-- or null), field_columns (r."f3", ...: the staged columns that later statements read, see
-- ingest._later_fields; the others are only read here).
-- classified lives in the batch's scratch catalog (warehouse.db.scratch: a file with small row
-- groups, so that the statements over it scan on every thread; a temp table is one row group up
-- to 122,880 rows, scanned by one thread).
create or replace table scratch.classified as
with

rec as (                   -- grain: one row per data record that DuckDB's CSV reader accepts, in file order
    select
        {id_expr}::varchar                       as raw_id,
        {date_expr}::varchar                     as raw_date,
        {field_columns_csv}                      -- the profile's columns: <expr>::varchar as "f<position>"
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
        max_line_size = $max_line_size,  -- the record limit (ingest.MAX_RECORD_BYTES, 16 MiB) and its line end;
                                         -- the record scan refuses a file with a longer record
        buffer_size = $buffer_size       -- twice that: with the default buffer for a 16 MiB line, DuckDB
                                         -- read a 27 MB file on one thread
    )
),

parsed as (                -- grain: one row per accepted record
    select
        nullif(trim(r.raw_id), '') as report_id,
        nullif(trim(r.raw_date), '') as date_text,
        {codes} as codes,
        {names} as names,
        {field_columns}
    from rec as r
),

checked as (               -- grain: one row per accepted record, with the first reason to refuse it
    select
        *,
        try_strptime(date_text, $date_formats)::date as report_date,
        {bad_code} as bad_code
    from parsed
),

reasoned as (              -- grain: one row per accepted record
    select
        * exclude (bad_code),
        case
            when report_id is null then 'missing report id'
            when date_text is null and $date_required then 'missing date'
            when date_text is not null and report_date is null
                then 'unparseable date ''' || date_text || ''' (expected ' || array_to_string($date_formats, ' or ') || ')'
            when bad_code is not null then 'product code ''' || bad_code || ''' is not a number'
        end as reason
    from checked
)

select
    * exclude (date_text),
    case when reason is not null then 'rejected' else 'new' end as status
from reasoned
