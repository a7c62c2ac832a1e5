-- One field's tally for the batch (run per mapped field, {n} = its number): how many new reports
-- had it valid, missing or invalid, and one invalid raw value as an example.
-- Grain: one row. Reads report_fields.
select
    count(*) filter (where f{n}.s = 'ok'),
    count(*) filter (where f{n}.s = 'missing'),
    count(*) filter (where f{n}.s = 'invalid'),
    min(r{n}) filter (where f{n}.s = 'invalid')
from report_fields
