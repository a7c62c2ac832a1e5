-- batch_fields: one field's tally for one batch (from field_counts.sql).
insert into batch_fields (batch_id, field, present, missing, invalid, example)
values ($batch_id, $field, $present, $missing, $invalid, $example)
