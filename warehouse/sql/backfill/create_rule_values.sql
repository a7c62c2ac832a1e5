-- Backfill: the raw rule-column values to keep (report_rule_values), one row per (batch, report,
-- column); filled file by file, then applied in one transaction by delete_rule_values.sql and insert_rule_values.sql.
create or replace temp table backfill_rule_values (
    batch_id  INTEGER,
    source    VARCHAR,
    report_id VARCHAR,
    "column"  VARCHAR,
    value     VARCHAR
)
