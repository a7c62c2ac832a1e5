-- Move each reader error's line_byte_position to the start of the record it belongs to: DuckDB's
-- reject table can place it on the blank lines before that record (seen with DuckDB 2.0.1: a short
-- row after two blank lines is reported at the second blank line), and rejected_records.sql finds the
-- record by position. Reads reject_positions (original -> aligned, one row per distinct position,
-- from ingest._align_reject_positions).
update csv_rejects
set line_byte_position = p.aligned
from reject_positions as p
where csv_rejects.line_byte_position = p.original
