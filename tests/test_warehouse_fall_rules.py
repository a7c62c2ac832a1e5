"""The NEISS fall rules on real-sample-like narratives, in both NEISS profiles (one ingest each)."""
from __future__ import annotations

import pytest

from tests.warehouse_helpers import neiss_row, query, write_rows
from warehouse.ingest import ingest_files

CASES = [   # (narrative, the patient fell?) -- worded as in neiss_2017_2021_sample_10000.csv
    ("10YOF WHO PRESENTS AFTER A FALL ONTO HER LEFT ELBOW FROM A HOVERBOARD. DX: CLOSED FX HUMERUS", True),
    ("77YOF WAS CARRYING *** AND HAD A MECHANICAL FALL ONTO HER KNEES ON CARPETED AREA DX: ECCHYMOSIS", True),
    ("30 YOF AFTER RIDING MINI BIKE, NO HELMET, ACCIDENTALLY FELL OVER ONTO HER SIDE. DX: ABRASION", True),
    ("85YOF S/P FALL AT HOME, HIT HEAD ON NIGHTSTAND DX CHI", True),
    ("4YOM FELL ONTO HIS RIGHT HAND FROM THE COUCH DX WRIST FX", True),
    ("SHE SLIPPED AND FELL ON HER BACK IN THE TUB", True),
    ("87YOF GLF AT HOME DX HIP FX", True),
    ("PT TRIPPED OVER THE CORD AND HIT FLOOR", True),
    ("TV FELL ON PT", False),
    ("A BOX FELL ON HIS HEAD", False),
    ("KNIFE SLIPPED", False),
    ("44 YOM HAD A WOODEN BOX FALL ON  HIS HAND. DX: RIGHT INDEX FINGER LACERATION.", False),
    ("40 YOF HAD A GARAGE DOOR FALL ON HER SHOULDER. DX CONTUSION", False),
    ("17YOF MIRROR FELL ON PT HEAD WHILE OPENING A DRESSER DRAWER; DX CONCUSSION", False),
    ("63YOF WAS PULLING DOWN THE DOOR OF HER ATTIC AND IT FELL ONTO FACE DX: FRACTURED NOSE", False),
    ("3YOM CLIMBED ON THE DRESSER AND IT FELL OVER ON TOP OF PT. DX L FEMUR FX", False),
    ("51 YOF REMOVING AVOCADO PIT AND KNIFE SLIPPED AND CUT FINGER DX: LAC LT INDEX FINGER", False),
    ("34 YOF USING A BOX CUTTER WHEN IT SLIPPED AND CUT FINGER DX: LAC FINGER", False),
]


def _row(profile: str, case: str, narrative: str) -> list[str]:
    if profile == "neiss":
        return neiss_row(case, narrative=narrative)
    return neiss_row(case, date="2019-01-15", diagnosis="CONTUSIONS, ABRASIONS",
                     products=("STAIRS OR STEPS", "0", "0"), narrative=narrative)


@pytest.fixture(scope="module", params=["neiss", "neiss-decoded"])
def falls(request, tmp_path_factory) -> set[str]:
    """The case numbers typed fall when CASES are ingested with the profile."""
    tmp = tmp_path_factory.mktemp(request.param)
    rows = [_row(request.param, str(i), text) for i, (text, _) in enumerate(CASES, 1)]
    db = tmp / "warehouse.duckdb"
    [batch] = ingest_files(db, [write_rows(tmp / "falls.csv", rows)], request.param)
    assert batch["rows_loaded"] == len(CASES)
    return {r for (r,) in query(db, "select report_id from report_types where accident_type = 'fall'")}


@pytest.mark.parametrize("case", range(1, len(CASES) + 1), ids=[t[:40] for t, _ in CASES])
def test_fall_rule(falls, case):
    narrative, fell = CASES[case - 1]
    assert (str(case) in falls) is fell, narrative
