-- The warehouse schema (DESIGN §3). Idempotent: run on every connect.
-- Grain of each table is stated above it. The report tables carry no PRIMARY KEY: DuckDB keeps
-- such indexes in memory, so they would make memory grow with the warehouse and slow bulk loads
-- several-fold. Their keys are unique by construction: ingest (the only writer, under the lock
-- file beside the database) loads a (source, report_id) only when it is not there yet.

-- one row per ingested file (a batch); sha256 is unique: the same file is never loaded twice
CREATE SEQUENCE IF NOT EXISTS batch_ids START 1;
CREATE TABLE IF NOT EXISTS batches (
    batch_id        INTEGER PRIMARY KEY DEFAULT nextval('batch_ids'),
    source          VARCHAR NOT NULL,      -- e.g. 'neiss', 'nite', 'jikojoho' (the profile's source)
    profile         VARCHAR NOT NULL,      -- profile name or path used
    file            VARCHAR NOT NULL,      -- file name as given
    sha256          VARCHAR NOT NULL UNIQUE,
    bytes           BIGINT NOT NULL,
    rows_read       BIGINT NOT NULL,
    rows_loaded     BIGINT NOT NULL,
    rows_rejected   BIGINT NOT NULL,
    rows_duplicate  BIGINT NOT NULL,
    products_without_code BIGINT NOT NULL DEFAULT 0,  -- product labels the code table lacks
    loaded_at       TIMESTAMP NOT NULL
);

-- one row per accident report; key (source, report_id)
CREATE TABLE IF NOT EXISTS reports (
    source      VARCHAR NOT NULL,
    report_id   VARCHAR NOT NULL,
    batch_id    INTEGER NOT NULL,
    line_no     BIGINT NOT NULL,           -- 1-based physical line of the record in its file (header = 1)
    report_date DATE,
    narrative   VARCHAR                    -- the free-text columns joined with ' | '
);

-- one row per (report, product position); key (source, report_id, position); position 1..3 for NEISS
CREATE TABLE IF NOT EXISTS report_products (
    source       VARCHAR NOT NULL,
    report_id    VARCHAR NOT NULL,
    position     SMALLINT NOT NULL,
    product_code INTEGER,                  -- null where the source gives only a name
    product_name VARCHAR                   -- null where the source gives only a code
);

-- one row per (report, accident type) that a profile rule assigned; key (source, report_id,
-- accident_type); a report may have none
CREATE TABLE IF NOT EXISTS report_types (
    source        VARCHAR NOT NULL,
    report_id     VARCHAR NOT NULL,
    accident_type VARCHAR NOT NULL,
    rule          VARCHAR NOT NULL         -- which rule fired first, e.g. 'diagnosis in (50,59,63)'
);

-- one row per rejected input row
CREATE TABLE IF NOT EXISTS quarantine (
    batch_id  INTEGER NOT NULL,
    file      VARCHAR NOT NULL,
    line_no   BIGINT NOT NULL,
    raw       VARCHAR NOT NULL,
    reason    VARCHAR NOT NULL
);

-- Report fields (DESIGN §1b), added in place to warehouses made before them (nothing is lost;
-- batches loaded before the upgrade have nulls until `homerisk ingest --backfill FILE`):
--   age_years   DOUBLE   age in years (NEISS codes 201–223 are months: 201 -> 1/12); null when unknown or invalid
--   sex         VARCHAR  'male', 'female', 'other' (the profile's mapping); null when unknown or invalid
--   location    VARCHAR  'home', 'farm', 'apartment', 'street', 'public', 'mobile home', 'industrial', 'school', 'sports'
--   disposition VARCHAR  e.g. 'released', 'admitted', 'fatality' (the profile's mapping)
--   weight      DOUBLE   the survey weight (> 0), stratum VARCHAR, psu VARCHAR: the sample design
ALTER TABLE reports ADD COLUMN IF NOT EXISTS age_years DOUBLE;
ALTER TABLE reports ADD COLUMN IF NOT EXISTS sex VARCHAR;
ALTER TABLE reports ADD COLUMN IF NOT EXISTS location VARCHAR;
ALTER TABLE reports ADD COLUMN IF NOT EXISTS disposition VARCHAR;
ALTER TABLE reports ADD COLUMN IF NOT EXISTS weight DOUBLE;
ALTER TABLE reports ADD COLUMN IF NOT EXISTS stratum VARCHAR;
ALTER TABLE reports ADD COLUMN IF NOT EXISTS psu VARCHAR;
-- the sha256 of the profile file a batch was loaded (or backfilled) with: part of a version's lineage
ALTER TABLE batches ADD COLUMN IF NOT EXISTS profile_sha256 VARCHAR;
-- whether the file was generated (its header carries warehouse.synthetic's marker column, as every
-- demo_data export does); null for batches loaded before the column existed (taken as real)
ALTER TABLE batches ADD COLUMN IF NOT EXISTS synthetic BOOLEAN;

-- one row per (batch, report field) the batch's profile maps: how many of the batch's loaded
-- reports had the field missing (empty or an "unknown" code) or invalid (a value the profile
-- cannot read, e.g. age 999, a negative weight, an unknown location code); both become null.
CREATE TABLE IF NOT EXISTS batch_fields (
    batch_id  INTEGER NOT NULL,
    field     VARCHAR NOT NULL,
    present   BIGINT NOT NULL,       -- loaded reports with a valid value
    missing   BIGINT NOT NULL,
    invalid   BIGINT NOT NULL,
    example   VARCHAR                -- one invalid raw value, null when none
);

-- one row per (report, rule column) whose raw value the reports table does not keep otherwise (e.g.
-- NEISS Diagnosis; a rule on the narrative reads reports.narrative), empty values left out: what
-- `homerisk ingest --reclassify` applies a profile's current rules to, without the file.
-- Key (source, report_id, "column").
CREATE TABLE IF NOT EXISTS report_rule_values (
    source    VARCHAR NOT NULL,
    report_id VARCHAR NOT NULL,
    "column"  VARCHAR NOT NULL,     -- the profile's logical column, e.g. 'diagnosis'
    value     VARCHAR NOT NULL
);
-- the logical rule columns whose values report_rule_values keeps for a batch; null for batches
-- loaded before it existed (`ingest --backfill FILE` fills them)
ALTER TABLE batches ADD COLUMN IF NOT EXISTS rule_columns VARCHAR[];
