-- reports: the batch's new reports; narrative = the free-text fields, each trimmed, the empty
-- ones left out, joined with ' | ' (null when none is left); the report fields the profile maps,
-- read by the field fragments (the others stay null); line_no from good_lines (rowid + 2 where
-- the record scan did not place the record).
-- Brace placeholders: narrative_expr (concat_ws(' | ', nullif(trim(fields[$text_1]), ''), ...) over
-- the text columns' positions (bound), or null without text columns; plain functions rather than
-- list lambdas, several times faster per row); field_columns / field_values (", age_years" and the
-- field's fragment per mapped field; empty without any); line_join: the left join of good_lines
-- below, or empty when no record sits off line rowid + 2 (lines_moved.sql): then the coalesce
-- gives rowid + 2 either way, and without a join the insert runs as a batch insert on every
-- thread (with one, on one thread, as insertion order is kept).
-- Grain: one row per (source, report_id).
insert into reports (source, report_id, batch_id, line_no, report_date, narrative{field_columns})
select
    $source,
    report_id,
    $batch_id,
    {line_no_expr},
    report_date,
    nullif({narrative_expr}, ''){field_values}
from classified as c
{line_join}
where c.status = 'new'
