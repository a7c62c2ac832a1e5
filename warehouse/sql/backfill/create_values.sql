-- Backfill: the values to set, one row per (batch, report); filled file by file, then applied in
-- one transaction by update_reports.sql.
create or replace temp table backfill_values (
    batch_id    INTEGER,
    report_id   VARCHAR,
    age_years   DOUBLE,
    sex         VARCHAR,
    location    VARCHAR,
    disposition VARCHAR,
    weight      DOUBLE,
    stratum     VARCHAR,
    psu         VARCHAR
)
