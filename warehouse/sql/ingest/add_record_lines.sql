-- Append one chunk of the record scan (the registered Arrow table record_chunk) to record_lines.
insert into scratch.record_lines
select idx, byte_pos, line_no
from record_chunk
