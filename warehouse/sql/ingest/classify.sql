-- classified: every staged record checked and classified as new, duplicate or rejected.
-- Grain: one row per staged record. Rejected: a missing report id, a missing (when required) or
-- unparseable date, a product code that is not a number. Duplicate: a report id seen earlier in
-- this file or already in the warehouse for this source (each duplicate record counts once).
-- $source, $date_formats, $date_required, $absent (upper-cased values that mean "no product").
create or replace temp table classified as
with

parsed as (                -- grain: one row per staged record
    select
        rec,
        line_no,
        nullif(trim(raw_id), '') as report_id,
        nullif(trim(raw_date), '') as date_text,
        try_strptime(nullif(trim(raw_date), ''), $date_formats)::date as report_date,
        list_transform(codes, lambda c: case when c is null or list_contains($absent, upper(trim(c))) then null else trim(c) end) as codes,
        list_transform(names, lambda n: case when n is null or list_contains($absent, upper(trim(n))) then null else trim(n) end) as names,
        texts,
        rule_inputs
    from rec
),

checked as (               -- grain: one row per staged record, with the first reason to refuse it
    select
        *,
        case
            when report_id is null then 'missing report id'
            when date_text is null and $date_required then 'missing date'
            when date_text is not null and report_date is null
                then 'unparseable date ''' || date_text || ''' (expected ' || array_to_string($date_formats, ' or ') || ')'
            when len(list_filter(codes, lambda c: c is not null and try_cast(c as integer) is null)) > 0
                then 'product code ''' || list_filter(codes, lambda c: c is not null and try_cast(c as integer) is null)[1] || ''' is not a number'
        end as reason
    from parsed
),

ranked as (                -- grain: one row per staged record; nth = order among valid records of one id
    select *, row_number() over (partition by report_id, reason is null order by rec) as nth
    from checked
),

known as (                 -- grain: one row per report id already loaded for this source
    select report_id
    from reports
    where source = $source
)

select
    r.*,
    case
        when r.reason is not null then 'rejected'
        when r.nth > 1 or k.report_id is not null then 'duplicate'
        else 'new'
    end as status
from ranked as r
left join known as k on k.report_id = r.report_id and r.reason is null
