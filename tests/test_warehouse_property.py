"""Property tests over malformed rows: no traceback, nothing lost, the accounting identity holds."""
from __future__ import annotations

import csv
import io
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, example, given, settings, strategies as st

from tests.warehouse_helpers import neiss_row, query
from warehouse.errors import UserError
from warehouse.ingest import ingest_files
from demo_data.neiss import HEADER

TEXT = st.text(alphabet=st.sampled_from(list("ABC xyz019,;\"'\t\n|/#*-.") + ["é", "①", "包", "丁"]), max_size=30)
KINDS = ("valid", "valid", "valid", "no_id", "bad_date", "bad_code", "short", "long", "blank")

row_strategy = st.tuples(st.sampled_from(KINDS), st.integers(1, 8), TEXT)


def _render(rows) -> tuple[str, dict]:
    """The file text and what must come out of it."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(HEADER)
    expected = {"rows_read": 0, "rows_loaded": 0, "rows_rejected": 0, "rows_duplicate": 0}
    seen = set()
    for kind, case, text in rows:
        if kind == "blank":
            out.write("\n")
            continue
        expected["rows_read"] += 1
        row = neiss_row(str(case), narrative=text)
        if kind == "no_id":
            row[0] = ""
        elif kind == "bad_date":
            row[1] = "2019/31/31"
        elif kind == "bad_code":
            row[16] = "4x4"
        if kind == "short":
            line = io.StringIO()
            csv.writer(line, lineterminator="\n").writerow(row[:-3])
            out.write(line.getvalue())
        elif kind == "long":
            writer.writerow(row + ["extra"])
        else:
            writer.writerow(row)
        if kind != "valid":
            expected["rows_rejected"] += 1
        elif str(case) in seen:
            expected["rows_duplicate"] += 1
        else:
            seen.add(str(case))
            expected["rows_loaded"] += 1
    return out.getvalue(), expected


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(row_strategy, min_size=1, max_size=25))
# DuckDB placed this short row's reject at the blank line before it, and it was quarantined with line 2
@example([("valid", 1, ""), ("blank", 1, ""), ("blank", 1, ""), ("short", 1, "")])
@example([("blank", 1, ""), ("blank", 1, "")])                  # a header and blank lines: refused
def test_every_malformed_row_is_accounted_for(rows):
    text, expected = _render(rows)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.csv"
        path.write_text(text, encoding="utf-8", newline="")
        db = Path(tmp) / "warehouse.duckdb"
        if expected["rows_read"] == 0:
            try:
                ingest_files(db, [path], "neiss")
            except UserError as err:
                assert "no data rows" in str(err)
            else:
                raise AssertionError("a file without data rows must be refused")
            return
        if expected["rows_rejected"] == expected["rows_read"]:      # nothing fits: refused, nothing recorded
            try:
                ingest_files(db, [path], "neiss")
            except UserError as err:
                assert str(path) in str(err) and "does not fit profile 'neiss'" in str(err)
            else:
                raise AssertionError("a file whose every row is rejected must be refused")
            assert not db.exists()
            return
        [batch] = ingest_files(db, [path], "neiss")
        assert {k: batch[k] for k in expected} == expected
        assert batch["line_numbers_exact"]
        assert query(db, "select count(*) from reports")[0][0] == expected["rows_loaded"]
        assert query(db, "select count(*) from quarantine")[0][0] == expected["rows_rejected"]
        assert query(db, "select count(*) - count(distinct (source, report_id)) from reports")[0][0] == 0
        # each quarantined line is a real line of the file holding that record's first field
        lines = text.split("\n")
        for line_no, raw in query(db, "select line_no, raw from quarantine"):
            assert lines[line_no - 1] == raw.split("\n")[0]


@settings(max_examples=15, deadline=None)
@given(st.binary(min_size=1, max_size=300))
def test_arbitrary_bytes_never_raise_anything_but_user_error(data):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "junk.csv"
        path.write_bytes((",".join(HEADER) + "\n").encode() + data)
        db = Path(tmp) / "warehouse.duckdb"
        try:
            [batch] = ingest_files(db, [path], "neiss")
        except UserError:
            return
        assert batch["rows_read"] == batch["rows_loaded"] + batch["rows_rejected"] + batch["rows_duplicate"]
        assert query(db, "select count(*) from quarantine")[0][0] == batch["rows_rejected"]
