-- batch_fields: the batch's field tallies (from field_counts.sql), all fields in one statement:
-- $field, $present, $missing, $invalid, $example are lists of one element per field (unnested
-- side by side). Grain: one row per (batch, field).
insert into batch_fields (batch_id, field, present, missing, invalid, example)
select
    $batch_id,
    unnest($field::varchar[]),
    unnest($present::bigint[]),
    unnest($missing::bigint[]),
    unnest($invalid::bigint[]),
    unnest($example::varchar[])
