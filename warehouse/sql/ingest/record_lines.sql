-- record_lines: where every non-blank data record of the file starts (filled from Python's scan,
-- through a cursor of its own: qualified, as a cursor does not search the scratch catalog).
-- Grain: one row per data record, idx = 0-based position in the file.
create or replace table scratch.record_lines (
    idx      bigint,
    byte_pos bigint,
    line_no  bigint
)
