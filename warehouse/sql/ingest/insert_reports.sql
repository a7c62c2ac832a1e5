-- reports: the batch's new reports; narrative = the free-text fields, each trimmed, the empty
-- ones left out, joined with ' | ' (null when none is left).
-- Brace placeholder narrative_expr: concat_ws(' | ', nullif(trim(fields[$text_1]), ''), ...) over
-- the text columns' positions (bound), or null without text columns; plain functions rather than
-- list lambdas, several times faster per row.
-- Grain: one row per (source, report_id).
insert into reports (source, report_id, batch_id, line_no, report_date, narrative)
select
    $source,
    report_id,
    $batch_id,
    line_no,
    report_date,
    nullif({narrative_expr}, '')
from classified
where status = 'new'
