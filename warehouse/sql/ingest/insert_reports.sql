-- reports: the batch's new reports; narrative = the free-text fields (positions $text_idx) joined.
-- Grain: one row per (source, report_id).
insert into reports (source, report_id, batch_id, line_no, report_date, narrative)
select
    $source,
    report_id,
    $batch_id,
    line_no,
    report_date,
    nullif(array_to_string(list_filter(list_transform(list_select(fields, $text_idx), lambda t: nullif(trim(t), '')), lambda t: t is not null), ' | '), '')
from classified
where status = 'new'
