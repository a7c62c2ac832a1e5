-- batch_fields: one field's tally for the batch (a fragment run per mapped field, {n} = its number):
-- how many new reports had it valid, missing or invalid, and one invalid raw value as an example.
-- Grain: one row per (batch, field). Reads report_fields.
insert into batch_fields (batch_id, field, present, missing, invalid, example)
select
    $batch_id,
    $field,
    count(*) filter (where f{n}.s = 'ok'),
    count(*) filter (where f{n}.s = 'missing'),
    count(*) filter (where f{n}.s = 'invalid'),
    min(r{n}) filter (where f{n}.s = 'invalid')
from report_fields
