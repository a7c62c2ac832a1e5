-- reports: the batch's new reports; narrative = the free-text fields, each trimmed, the empty
-- ones left out, joined with ' | ' (null when none is left); the report fields the profile maps,
-- read by the field fragments (the others stay null); line_no from good_lines (rowid + 2 where
-- the record scan did not place the record).
-- Brace placeholders: narrative_expr (concat_ws(' | ', nullif(trim(fields[$text_1]), ''), ...) over
-- the text columns' positions (bound), or null without text columns; plain functions rather than
-- list lambdas, several times faster per row); field_columns / field_values (", age_years" and the
-- field's fragment per mapped field; empty without any).
-- Grain: one row per (source, report_id).
insert into reports (source, report_id, batch_id, line_no, report_date, narrative{field_columns})
select
    $source,
    report_id,
    $batch_id,
    coalesce(g.line_no, c.rowid + 2),
    report_date,
    nullif({narrative_expr}, ''){field_values}
from classified as c
left join good_lines as g on g.rec = c.rowid
where c.status = 'new'
