"""A deterministic NEISS-style export for the demo and the benchmarks when real data is absent.

Reports are drawn from household scenarios with REAL NEISS codes (products, diagnoses, body
parts; labels as in the official NEISS_FMT table): a knife laceration, a towel that caught fire on
a gas range, a fall down the stairs over a rug, ... Some scenarios involve two or three products,
which gives the priors real context pairs. ``malformed=True`` adds a few rows that must end in
quarantine (a missing case number, an impossible date, a product code that is not a number, a row
with a field too few) and one repeated case number (a duplicate).

``style="yearly"``: numeric codes and MM/DD/YYYY dates as the official ``neissYYYY`` files
(profile ``neiss``); ``style="decoded"``: text labels, ISO dates and ``0`` for absent products
(profile ``neiss-decoded``). A ``.tsv`` path is written tab-separated without quoting.
"""
from __future__ import annotations

import csv
import datetime as dt
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HEADER = ["CPSC_Case_Number", "Treatment_Date", "Age", "Sex", "Race", "Other_Race", "Hispanic", "Body_Part",
          "Diagnosis", "Other_Diagnosis", "Body_Part_2", "Diagnosis_2", "Other_Diagnosis_2", "Disposition",
          "Location", "Fire_Involvement", "Product_1", "Product_2", "Product_3", "Alcohol", "Drug", "Narrative",
          "Stratum", "PSU", "Weight"]

# Official NEISS_FMT labels (format PROD) of the products used here.
PRODUCTS = {
    464: "KNIVES, NOT ELSEWHERE CLASSIFIED", 463: "CANDLES, CANDLESTICKS AND OTHER CANDLE HOLDERS",
    666: "TOWELS OR CLOTHS", 1842: "STAIRS OR STEPS", 279: "GAS RANGES OR OVENS",
    278: "ELECTRIC RANGES OR OVENS (EXCL COUNTER-TOP OVENS)", 4078: "LADDERS, OTHER OR NOT SPECIFIED",
    676: "RUGS OR CARPETS, NOT SPECIFIED", 612: "RUNNERS, THROW RUGS OR DOORMATS", 247: "IRONS, NOT SPECIFIED",
    348: "PORTABLE ELECTRIC HEATERS", 269: "ELECTRIC KETTLES OR HOT POTS", 685: "EXTENSION CORDS",
    611: "BATHTUBS OR SHOWERS", 4074: "CHAIRS, OTHER OR NOT SPECIFIED", 4076: "BEDS OR BEDFRAMES, OTHER OR NOT SPECIFIED",
    4057: "TABLES (EXCL.  BABY CHANGING TABLES, BILLIARD OR POOL TABLES", 1807: "FLOORS OR FLOORING MATERIALS",
    1864: "COUNTERS OR COUNTERTOPS", 420: "MANUAL SCISSORS", 424: "GLASS DRINKING GLASSES",
    1893: "DOORS, OTHER OR NOT SPECIFIED", 264: "MICROWAVE OVENS", 466: "COOKWARE, NOT SPECIFIED",
    4056: "CABINETS, RACKS, ROOM DIVIDERS AND SHELVES, NEC", 649: "TOILETS", 648: "SINKS",
}
DIAGNOSES = {46: "BURN, ELECTRICAL", 48: "BURN, SCALD", 50: "AMPUTATION", 51: "BURNS, THERMAL", 52: "CONCUSSION",
             53: "CONTUSIONS, ABR.", 57: "FRACTURE", 59: "LACERATION", 62: "INTERNAL INJURY", 63: "PUNCTURE",
             64: "STRAIN, SPRAIN", 65: "ANOXIA", 71: "OTHER"}
BODY_PARTS = {0: "INTERNAL", 30: "SHOULDER", 33: "LOWER ARM", 34: "WRIST", 35: "KNEE", 37: "ANKLE", 75: "HEAD",
              76: "FACE", 79: "LOWER TRUNK", 82: "HAND", 83: "FOOT", 84: "25-50% OF BODY", 92: "FINGER", 93: "TOE"}
FIRE = {0: "NO/?", 1: "FD", 2: "NO FD", 3: "? FD"}
SEX = {1: "MALE", 2: "FEMALE"}
RACE = {0: "N.S.", 1: "WHITE", 2: "BLACK/AFRICAN AMERICAN", 4: "ASIAN"}
HISPANIC = {0: "Unk/Not stated", 1: "Yes", 2: "No"}
DISPOSITION = {1: "TREATED/EXAMINED AND RELEASED", 4: "TREATED AND ADMITTED/HOSPITALIZED"}
LOCATION = {1: "HOME"}
ALC_DRUG = {0: "No/Unk"}


@dataclass(frozen=True)
class Scenario:
    weight: float
    products: tuple[int, ...]
    diagnoses: tuple[int, ...]
    body_parts: tuple[int, ...]
    narratives: tuple[str, ...]
    fire: tuple[int, ...] = (0,)


SCENARIOS = (
    Scenario(9, (464,), (59, 59, 59, 63, 50), (92, 82), (
        "{age}{sx} CUT {his} FINGER WITH A KITCHEN KNIFE WHILE SLICING BAGELS DX LACERATION",
        "{age}{sx} WAS CUTTING AN AVOCADO AND THE KNIFE SLIPPED INTO {his} PALM DX HAND LACERATION",
        "{age}{sx} STABBED HAND WITH A STEAK KNIFE WHILE WASHING DISHES DX PUNCTURE WOUND")),
    Scenario(3, (464, 1864), (59,), (92, 82), (
        "{age}{sx} REACHED FOR A KNIFE LEFT ON THE COUNTER AND CUT {his} HAND DX LACERATION",
        "{age}{sx} KNIFE FELL OFF THE COUNTERTOP AND CUT {his} FOOT DX LACERATION")),
    Scenario(2, (420,), (59, 63), (92, 82), (
        "{age}{sx} CUT FINGER WITH SCISSORS OPENING A PACKAGE AT HOME DX LACERATION",)),
    Scenario(3, (424, 648), (59,), (82, 92), (
        "{age}{sx} DRINKING GLASS BROKE IN THE SINK WHILE WASHING IT, CUT {his} HAND DX LACERATION",)),
    Scenario(5, (279,), (51, 51, 48), (82, 33, 76), (
        "{age}{sx} BURNED {his} HAND ON A HOT GAS STOVE BURNER WHILE COOKING DX THERMAL BURN",
        "{age}{sx} TOUCHED THE OVEN RACK WHILE BAKING DX 2ND DEGREE BURN FOREARM"), (0, 0, 2)),
    Scenario(4, (666, 279), (51, 65), (82, 84, 0), (
        "{age}{sx} DISH TOWEL CAUGHT FIRE ON THE GAS STOVE, TRIED TO PUT IT OUT DX BURNS HAND",
        "{age}{sx} KITCHEN TOWEL LEFT NEAR STOVE BURNER IGNITED, SMOKE INHALATION DX THERMAL BURN"), (1, 2, 3)),
    Scenario(2, (666, 278), (51,), (82,), (
        "{age}{sx} TOWEL TOUCHED THE ELECTRIC RANGE COIL AND CAUGHT FIRE, BURNED {his} HAND DX BURN",), (2, 3)),
    Scenario(3, (463,), (51, 51, 53), (82, 76), (
        "{age}{sx} CANDLE TIPPED OVER AND SET CURTAIN ON FIRE, BURNED HAND PUTTING IT OUT DX BURN",
        "{age}{sx} HAIR CAUGHT FIRE FROM A LIT CANDLE ON THE TABLE DX BURN FACE"), (1, 2, 3)),
    Scenario(2, (463, 4057), (51,), (82,), (
        "{age}{sx} CANDLE ON THE DINING TABLE IGNITED A NAPKIN, BURNED {his} FINGERS DX THERMAL BURN",), (2, 3)),
    Scenario(2, (269,), (48,), (82, 79, 83), (
        "{age}{sx} SPILLED BOILING WATER FROM AN ELECTRIC KETTLE ON {his} HAND DX SCALD BURN",)),
    Scenario(2, (466, 279), (48, 51), (33, 82), (
        "{age}{sx} POT OF HOT WATER ON THE STOVE SPILLED ONTO {his} ARM DX SCALD",), (0,)),
    Scenario(2, (247,), (51,), (82, 33), (
        "{age}{sx} TOUCHED A HOT CLOTHES IRON WHILE IRONING SHIRT DX BURN HAND",)),
    Scenario(2, (348, 685), (51, 46), (82, 84), (
        "{age}{sx} SPACE HEATER PLUGGED INTO AN EXTENSION CORD OVERHEATED AND CAUGHT FIRE DX BURNS",
        "{age}{sx} EXTENSION CORD TO THE PORTABLE HEATER SPARKED, BURNED HAND DX ELECTRICAL BURN"), (1, 2, 3)),
    Scenario(2, (348,), (51,), (83, 35), (
        "{age}{sx} LEG TOUCHED A PORTABLE SPACE HEATER WHILE SLEEPING DX THERMAL BURN",), (0, 3)),
    Scenario(10, (1842,), (57, 53, 64, 62), (37, 35, 75, 34), (
        "{age}{sx} FELL DOWN THE STAIRS AT HOME DX ANKLE FRACTURE",
        "PT {age}{sx} MISSED A STEP AND FELL ON STAIRS DX CONTUSION KNEE",
        "{age}{sx} SLIPPED ON THE STEPS CARRYING LAUNDRY DX SPRAIN ANKLE")),
    Scenario(4, (676, 1842), (57, 53, 64), (37, 34, 75), (
        "{age}{sx} TRIPPED ON A RUG AT THE TOP OF THE STAIRS AND FELL DOWN SEVERAL STEPS DX WRIST FX",
        "{age}{sx} SLIPPED ON THE CARPET RUNNER ON THE STAIRS DX HEAD INJURY")),
    Scenario(4, (612, 1807), (57, 53, 64), (34, 35, 79), (
        "{age}{sx} TRIPPED OVER A THROW RUG AND FELL TO THE FLOOR DX HIP CONTUSION",
        "GLF {age}{sx} SLIPPED ON A DOORMAT ONTO THE TILE FLOOR DX WRIST FRACTURE")),
    Scenario(6, (1807,), (57, 53, 62), (79, 75, 34), (
        "{age}{sx} SLIPPED ON WET KITCHEN FLOOR AND FELL DX HIP FRACTURE",
        "{age}{sx} GLF AT HOME HIT HEAD ON THE FLOOR DX CHI")),
    Scenario(3, (4078,), (57, 53), (37, 34, 79), (
        "{age}{sx} FELL FROM A LADDER WHILE CLEANING GUTTERS DX WRIST FRACTURE",
        "{age}{sx} STEP LADDER COLLAPSED AND PT FELL 4 FT DX ANKLE SPRAIN")),
    Scenario(2, (4078, 1807), (57,), (34, 79), (
        "{age}{sx} LADDER SLID ON THE FLOOR AND {sub} FELL DX FRACTURE",)),
    Scenario(3, (611,), (53, 57, 59), (75, 79, 30), (
        "{age}{sx} SLIPPED IN THE BATHTUB AND HIT {his} HEAD DX LACERATION SCALP",
        "{age}{sx} FELL GETTING OUT OF THE SHOWER DX RIB CONTUSION")),
    Scenario(3, (4074,), (53, 57), (75, 79), (
        "{age}{sx} FELL OFF A CHAIR WHILE STANDING ON IT TO REACH A SHELF DX CONTUSION",)),
    Scenario(2, (4074, 4057), (53, 59), (75, 76), (
        "{age}{sx} FELL FROM A CHAIR AND STRUCK THE EDGE OF THE TABLE DX FOREHEAD LACERATION",)),
    Scenario(4, (4076,), (53, 57), (75, 34), (
        "{age}{sx} ROLLED OUT OF BED AND FELL ONTO THE FLOOR DX HEAD INJURY",)),
    Scenario(3, (4076, 1807), (53,), (75, 30), (
        "{age}{sx} FELL OUT OF BED ONTO THE HARDWOOD FLOOR DX SHOULDER CONTUSION",)),
    Scenario(3, (4057,), (53, 59), (76, 75), (
        "{age}{sx} HIT HEAD ON THE CORNER OF A COFFEE TABLE WHILE PLAYING DX FOREHEAD LACERATION",)),
    Scenario(3, (1893,), (53, 57, 59), (92, 82), (
        "{age}{sx} CAUGHT FINGER IN A CLOSING DOOR DX FINGER FRACTURE",)),
    Scenario(2, (4056,), (53, 62), (75, 83), (
        "{age}{sx} A TV ON THE CABINET FELL ON PT DX HEAD CONTUSION",
        "{age}{sx} BOOKSHELF TIPPED OVER AND FELL ON {obj} DX FOOT CONTUSION")),
    Scenario(2, (264,), (48, 51), (82, 76), (
        "{age}{sx} HOT SOUP FROM THE MICROWAVE SPILLED ON {his} HAND DX SCALD",)),
    Scenario(2, (649, 1807), (53, 57), (75, 79), (
        "{age}{sx} FELL IN THE BATHROOM AND STRUCK HEAD ON THE TOILET DX CHI",)),
)
YEARS = (2019, 2023)


def write_neiss_export(path, n_reports: int = 3000, seed: int = 0, style: str = "yearly",
                       malformed: bool = True) -> Path:
    """Write ``n_reports`` NEISS-style records to ``path``; the same arguments give the same bytes."""
    if style not in ("yearly", "decoded"):
        raise ValueError(f"style must be 'yearly' or 'decoded', not {style!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    weights = np.array([s.weight for s in SCENARIOS], dtype=float)
    picks = rng.choice(len(SCENARIOS), size=n_reports, p=weights / weights.sum())
    ages = np.where(rng.random(n_reports) < 0.08, rng.integers(201, 224, n_reports), rng.integers(2, 95, n_reports))
    sexes = rng.integers(1, 3, n_reports)
    days = rng.integers(0, (dt.date(YEARS[1], 12, 31) - dt.date(YEARS[0], 1, 1)).days + 1, n_reports)
    choice = rng.random((n_reports, 6))
    strata, psus, weights_out = rng.choice(list("CSLMV"), n_reports), rng.integers(1, 100, n_reports), rng.uniform(4, 100, n_reports)
    yearly = style == "yearly"
    tsv = path.suffix.lower() == ".tsv"
    start = dt.date(YEARS[0], 1, 1)
    bad_rows = _malformed_rows(n_reports, rng) if malformed else {}

    def label(table: dict, code: int) -> str:
        return str(code) if yearly else table[code]

    with open(path, "w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, delimiter="\t" if tsv else ",", lineterminator="\n",
                            quoting=csv.QUOTE_NONE if tsv else csv.QUOTE_MINIMAL, escapechar="\\" if tsv else None)
        writer.writerow(HEADER)
        for i in range(n_reports):
            s = SCENARIOS[picks[i]]
            c = choice[i]
            sex = int(sexes[i])
            age = int(ages[i])
            date = start + dt.timedelta(days=int(days[i]))
            case = f"{date:%y}{i + 1:07d}"
            if i == 0:
                first_case = case
            products = list(s.products) + [0] * (3 - len(s.products))
            narrative = s.narratives[int(c[0] * len(s.narratives))].format(
                age=(f"{age - 200}MO" if age > 200 else f"{age}YO"), sx="M" if sex == 1 else "F",
                his="HIS" if sex == 1 else "HER", sub="HE" if sex == 1 else "SHE", obj="HIM" if sex == 1 else "HER")
            row = [
                case,
                date.strftime("%m/%d/%Y") if yearly else date.isoformat(),
                str(age), label(SEX, sex), label(RACE, (0, 1, 1, 2, 4)[int(c[1] * 5)]), "", label(HISPANIC, (0, 2, 2, 1)[int(c[2] * 4)]),
                label(BODY_PARTS, s.body_parts[int(c[3] * len(s.body_parts))]),
                label(DIAGNOSES, s.diagnoses[int(c[4] * len(s.diagnoses))]), "", "", "", "",
                label(DISPOSITION, 1 if c[5] < 0.93 else 4), label(LOCATION, 1),
                label(FIRE, s.fire[int(c[5] * len(s.fire))]),
                *[("0" if not p else str(p)) if yearly else ("0" if not p else PRODUCTS[p]) for p in products],
                label(ALC_DRUG, 0), label(ALC_DRUG, 0), narrative, str(strata[i]), str(int(psus[i])), f"{weights_out[i]:.4f}",
            ]
            if i in bad_rows:
                row = _spoil(bad_rows[i], row, yearly, first_case)
            writer.writerow(row)
    return path


def _malformed_rows(n: int, rng: np.random.Generator) -> dict[int, str]:
    """Row index -> kind for a few rows (about 1 in 500, at least 5) to quarantine, plus one duplicate."""
    if n < 10:
        return {}
    rows = sorted(int(r) for r in rng.choice(np.arange(1, n - 1), size=min(max(5, n // 500), n - 2), replace=False))
    bad = {r: MALFORMED[k % len(MALFORMED)] for k, r in enumerate(rows)}
    dup_at = next(i for i in range(n - 1, 0, -1) if i not in bad)
    bad[dup_at] = "duplicate"
    return bad


MALFORMED = ("missing case number", "impossible date", "product code not a number", "a field too few")


def _spoil(kind: str, row: list[str], yearly: bool, first_case: str) -> list[str]:
    row = list(row)
    if kind == "missing case number":
        row[0] = ""
    elif kind == "impossible date":
        row[1] = "02/30/2021" if yearly else "2021-02-30"
    elif kind == "product code not a number":
        if yearly:
            row[16] = "KNIFE"
        else:                              # labels are names: spoil the date instead
            row[1] = "yesterday"
    elif kind == "a field too few":
        row = row[:-1]
    elif kind == "duplicate":
        row[0] = first_case
    return row
