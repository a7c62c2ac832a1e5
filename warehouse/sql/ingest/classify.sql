-- classified: every accepted record checked and classified as new or rejected (duplicates are
-- marked next, by classify_duplicates.sql).
-- Grain: one row per accepted record. Rejected: a missing report id, a missing (when required) or
-- unparseable date, a product code that is not a number. Duplicate: a report id seen earlier in
-- this file or already in the warehouse for this source (each duplicate record counts once).
-- Only the record's own fields are read here, so the chain is one pass (no self-join that would
-- materialise every record's fields twice).
-- $source, $date_formats, $date_required, $absent (upper-cased values that mean "no product"),
-- Brace placeholders (identifiers only): codes / names (per product position, in a list literal:
-- `case when list_contains($absent, upper(trim(<its staged column>))) then null else trim(...) end`,
-- null for a position without that column), field_columns (r."f1", r."f2", ...).
create or replace temp table classified as
with

parsed as (                -- grain: one row per accepted record
    select
        r.rowid as rec,
        coalesce(g.line_no, r.rowid + 2) as line_no,
        g.byte_pos,
        nullif(trim(r.raw_id), '') as report_id,
        nullif(trim(r.raw_date), '') as date_text,
        {codes} as codes,
        {names} as names,
        {field_columns}
    from rec as r
    left join good_lines as g on g.rec = r.rowid
),

checked as (               -- grain: one row per accepted record, with the first reason to refuse it
    select
        *,
        try_strptime(date_text, $date_formats)::date as report_date,
        list_filter(codes, lambda c: c is not null and try_cast(c as integer) is null) as bad_codes
    from parsed
),

reasoned as (              -- grain: one row per accepted record
    select
        * exclude (bad_codes),
        case
            when report_id is null then 'missing report id'
            when date_text is null and $date_required then 'missing date'
            when date_text is not null and report_date is null
                then 'unparseable date ''' || date_text || ''' (expected ' || array_to_string($date_formats, ' or ') || ')'
            when len(bad_codes) > 0 then 'product code ''' || bad_codes[1] || ''' is not a number'
        end as reason
    from checked
)

select
    *,
    case when reason is not null then 'rejected' else 'new' end as status
from reasoned
