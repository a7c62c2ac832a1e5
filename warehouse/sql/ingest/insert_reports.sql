-- reports: the batch's new reports. Grain: one row per (source, report_id).
insert into reports (source, report_id, batch_id, line_no, report_date, narrative)
select
    $source,
    report_id,
    $batch_id,
    line_no,
    report_date,
    nullif(array_to_string(list_filter(list_transform(texts, lambda t: nullif(trim(t), '')), lambda t: t is not null), ' | '), '')
from classified
where status = 'new'
