-- report_fields: the report fields (DESIGN §1b) of the batch's new reports, read by the profile's
-- [fields] (one field_<kind>.sql fragment each): per field n, r<n> = its trimmed raw text (null when
-- empty) and f<n> = struct(v := the value or null, s := 'ok' | 'missing' | 'invalid').
-- Brace placeholders: raw_exprs (nullif(trim(fields[$fidx_n]), '') as r<n>, positions bound) and
-- field_exprs (the fragments, values bound).
-- Grain: one row per new record (rec). Reads classified.
create or replace temp table report_fields as
with

raw as (                   -- grain: one row per new record
    select rec, {raw_exprs}
    from classified
    where status = 'new'
)

select rec, {raw_columns}, {field_exprs}
from raw
