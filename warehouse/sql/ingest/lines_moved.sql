-- lines_moved: whether any accepted record sits off physical line rowid + 2 (a record before it
-- spans lines, a blank line, a refused record): only then does insert_reports.sql join good_lines.
-- Grain: one row.
select exists (from good_lines where line_no <> rec + 2)
