-- The tallies of the batch's report fields, one scan over the new records: per mapped field how
-- many had it missing (empty or an "unknown" code), or (second use) one invalid raw value as an
-- example. Present values are counted where they are stored (present_fields.sql); invalid =
-- loaded − present − missing.
-- Brace placeholder counts: the aggregates, built from the field fragments.
-- Grain: one row. Reads classified.
select {counts}
from classified
where status = 'new'
