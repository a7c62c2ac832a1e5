-- rule_hits: which rules fire for which new report (filled rule by rule from rule_*.sql).
-- Grain: one row per (new report, rule that fires).
create or replace temp table rule_hits (
    report_id varchar,
    rule_no   integer
)
