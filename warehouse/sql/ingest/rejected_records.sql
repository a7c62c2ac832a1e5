-- rejected_records: the records that the CSV reader refused, with their physical line.
-- Grain: one row per refused record (several reader errors on one record count once); idx is the
-- scanned record it starts in.
create or replace temp table rejected_records as
with

reader_errors as (         -- grain: one row per reader error
    select line_byte_position as byte_pos, line as reader_line, error_type, error_message, csv_line
    from csv_rejects
),

located as (               -- grain: one row per reader error, with the record it falls in
    select r.idx, coalesce(r.line_no, e.reader_line) as line_no, e.byte_pos, e.error_type, e.error_message, e.csv_line
    from reader_errors as e
    asof left join record_lines as r on e.byte_pos >= r.byte_pos
)

select
    any_value(idx) as idx,
    any_value(line_no) as line_no,
    coalesce(ltrim(any_value(csv_line), chr(10) || chr(13)), '') as raw,
    case any_value(error_type)
        when 'MISSING COLUMNS' then 'wrong number of fields (' || lower(any_value(error_message)) || ')'
        when 'TOO MANY COLUMNS' then 'wrong number of fields (' || lower(any_value(error_message)) || ')'
        when 'UNQUOTED VALUE' then 'broken quoting (' || lower(any_value(error_message)) || ')'
        else lower(any_value(error_type)::varchar) || ' (' || any_value(error_message) || ')'
    end as reason
from located
group by byte_pos
