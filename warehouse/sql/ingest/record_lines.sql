-- record_lines: where every non-blank data record of the file starts (filled from Python's scan).
-- Grain: one row per data record, idx = 0-based position in the file.
create or replace temp table record_lines (
    idx      bigint,
    byte_pos bigint,
    line_no  bigint
)
