-- read every value of one table (every column of every row group), so that DuckDB reads, and checks
-- the checksum of, each block that holds it; {table} is a quoted identifier
SELECT count(*), sum(hash(COLUMNS(*))) FROM {table};
