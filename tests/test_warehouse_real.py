"""The real NEISS samples in ../shared/data load with every row accounted for (skipped when absent)."""
from __future__ import annotations

from tests.warehouse_helpers import identity_holds, query
from warehouse.ingest import ingest_files


def test_three_real_samples_every_row_accounted_for(tmp_path, neiss_10000, neiss_1000, neiss_100, neiss_codes):
    db = tmp_path / "warehouse.duckdb"
    batches = ingest_files(db, [neiss_10000, neiss_1000, neiss_100], "neiss-decoded", codes=neiss_codes)
    assert [b["rows_read"] for b in batches] == [10000, 1000, 100]
    assert all(identity_holds(b) and b["line_numbers_exact"] for b in batches)
    loaded = sum(b["rows_loaded"] for b in batches)
    assert query(db, "select count(*) from reports")[0][0] == loaded
    assert query(db, "select count(*) from quarantine")[0][0] == sum(b["rows_rejected"] for b in batches)
    # the samples overlap a little: a case number seen in an earlier sample is a duplicate, not a new report
    assert sum(b["rows_duplicate"] for b in batches) == 10000 + 1000 + 100 - loaded - sum(b["rows_rejected"] for b in batches)
    # about 150 product mentions carry labels that the code table lacks (README of the data)
    assert 100 <= batches[0]["products_without_code"] <= 200
    assert query(db, "select count(*) from report_products where product_code = 464")[0][0] > 0
    types = dict(query(db, "select accident_type, count(*) from report_types group by 1"))
    assert set(types) == {"cut", "fire", "fall", "tipover", "poisoning", "choking", "drowning", "shock"} \
        and types["fall"] > types["cut"] > types["fire"] > 0          # issue 26: five hazard types
    # laceration/puncture/amputation is exactly the cut rule
    cut_labels = query(db, "select count(*) from report_types where accident_type = 'cut'")[0][0]
    assert cut_labels >= 1618 + 107 + 22        # LACERATION + PUNCTURE + AMPUTATION in the 10,000 sample


def test_real_sample_without_code_table_keeps_labels(tmp_path, neiss_100):
    db = tmp_path / "warehouse.duckdb"
    [batch] = ingest_files(db, [neiss_100], "neiss-decoded")
    assert batch["rows_read"] == 100 and identity_holds(batch)
    assert query(db, "select count(*) from report_products where product_code is not null")[0][0] == 0
    assert batch["products_without_code"] == query(db, "select count(*) from report_products")[0][0]
