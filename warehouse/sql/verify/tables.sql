-- every table of the warehouse catalog, with how many columns it has
SELECT table_name, column_count
FROM duckdb_tables()
WHERE database_name = 'warehouse' AND NOT temporary
ORDER BY table_name;
