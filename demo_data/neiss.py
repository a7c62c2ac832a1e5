"""A deterministic NEISS-style export for the demo and the benchmarks when real data is absent.

Every record uses REAL NEISS codes (products, diagnoses, body parts; labels as in the official
NEISS_FMT table). What happens in a report is drawn per product from a mix of outcomes (no type,
cut, fire, fall, cut and fall, fire and fall) calibrated on the real 10,000-report NEISS sample
(see ``SAMPLE_MIX``): most reports of most products are of none of the three types (strains,
contusions, ...), so single-object risks stay well below 1. The context is where the signal is:
a few two-product scenarios (``PAIRS``: towel on a stove, rug on the stairs, knife at a counter, a
cord across the floor, a candle by a curtain, ...) have outcome mixes far from those of their
products alone. Diagnosis, fire involvement and narrative are generated together so that the
profiles' type rules (diagnosis → cut/fire, fire involvement → fire, narrative → fall) give the
outcome drawn. ``malformed=True`` adds a few rows that must end in quarantine (a missing case
number, an impossible date, a product code that is not a number, a row with a field too few)
and one repeated case number (a duplicate).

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

from warehouse.synthetic import MARKER_COLUMN, MARKER_VALUE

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
    617: "DRAPERIES, CURTAINS, SHOWER CURTAINS(FABRIC OR PLASTIC)", 837: "WIRE, NOT SPECIFIED",
    679: "SOFAS, COUCHES, DAVENPORTS, DIVANS OR STUDIO COUCHES", 478: "DRINKING GLASSES, CUPS, AND MUGS",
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

# What a report is, in terms of the profiles' types ("none": strains, contusions, ... of no type).
OUTCOMES = ("none", "cut", "fire", "fall", "cut+fall", "fire+fall")

# Per product: reports with it per 10,000 reports, and the shares of OUTCOMES among them, rounded,
# measured on the real sample ../shared/data/neiss/neiss_2017_2021_sample_10000.csv ingested with
# `homerisk ingest FILE --profile neiss-decoded --codes neiss_fmt_codes.csv` (types from report_types,
# products from report_products; aggregate statistics only). Products marked "few" had fewer than 20
# reports in the sample: their shares are set by hand, close to those few reports and to the products
# like them (burns for heat sources).
SAMPLE_MIX: dict[int, tuple[int, tuple[float, ...]]] = {
    #        per 10k   none   cut  fire  fall  cut+fall fire+fall
    1807: (1344, (0.10, 0.01, 0.00, 0.80, 0.09, 0.00)),     # floors
    1842: (836, (0.17, 0.01, 0.00, 0.75, 0.07, 0.00)),      # stairs
    4076: (637, (0.26, 0.03, 0.00, 0.61, 0.10, 0.00)),      # beds
    4074: (265, (0.24, 0.06, 0.00, 0.59, 0.11, 0.00)),      # chairs
    4057: (247, (0.20, 0.12, 0.02, 0.39, 0.27, 0.00)),      # tables
    1893: (217, (0.55, 0.17, 0.00, 0.22, 0.06, 0.00)),      # doors
    464: (201, (0.05, 0.90, 0.00, 0.00, 0.05, 0.00)),       # knives
    611: (194, (0.19, 0.05, 0.02, 0.60, 0.14, 0.00)),       # bathtubs or showers
    679: (167, (0.35, 0.07, 0.00, 0.44, 0.14, 0.00)),       # sofas
    649: (130, (0.15, 0.04, 0.00, 0.66, 0.15, 0.00)),       # toilets
    676: (120, (0.09, 0.04, 0.01, 0.81, 0.05, 0.00)),       # rugs or carpets
    4056: (94, (0.34, 0.14, 0.01, 0.34, 0.17, 0.00)),       # cabinets and shelves
    4078: (88, (0.07, 0.00, 0.01, 0.82, 0.10, 0.00)),       # ladders
    1864: (64, (0.25, 0.13, 0.00, 0.42, 0.20, 0.00)),       # counters
    478: (54, (0.09, 0.57, 0.15, 0.06, 0.13, 0.00)),        # drinking glasses, cups and mugs
    648: (25, (0.28, 0.08, 0.12, 0.48, 0.04, 0.00)),        # sinks
    466: (21, (0.14, 0.00, 0.71, 0.00, 0.05, 0.10)),        # cookware
    612: (18, (0.05, 0.00, 0.00, 0.85, 0.10, 0.00)),        # throw rugs, doormats (few)
    264: (10, (0.05, 0.00, 0.70, 0.15, 0.00, 0.10)),        # microwave ovens (few)
    666: (9, (0.55, 0.10, 0.03, 0.28, 0.04, 0.00)),         # towels (few: 5 none, 3 fall, 1 cut+fall)
    420: (8, (0.10, 0.80, 0.00, 0.00, 0.10, 0.00)),         # scissors (few)
    837: (6, (0.20, 0.15, 0.00, 0.50, 0.15, 0.00)),         # wire (few)
    463: (5, (0.15, 0.15, 0.60, 0.00, 0.00, 0.10)),         # candles (few)
    617: (5, (0.35, 0.00, 0.10, 0.55, 0.00, 0.00)),         # curtains (few)
    685: (5, (0.20, 0.10, 0.10, 0.50, 0.10, 0.00)),         # extension cords (few)
    279: (4, (0.40, 0.05, 0.50, 0.05, 0.00, 0.00)),         # gas ranges or ovens (few)
    348: (3, (0.15, 0.00, 0.75, 0.00, 0.00, 0.10)),         # portable heaters (few)
    269: (2, (0.10, 0.00, 0.90, 0.00, 0.00, 0.00)),         # electric kettles (few)
    278: (1, (0.40, 0.05, 0.50, 0.05, 0.00, 0.00)),         # electric ranges (few)
    247: (1, (0.10, 0.00, 0.85, 0.05, 0.00, 0.00)),         # irons (few)
    424: (1, (0.10, 0.80, 0.00, 0.00, 0.10, 0.00)),         # glass drinking glasses (few)
}
# The demo needs the rare kitchen and fire hazards often enough to learn from a few thousand
# reports: single-product reports are drawn with weight max(real frequency, DEMO_MIN[code]).
DEMO_MIN = {666: 250, 463: 80, 617: 40, 279: 100, 278: 50, 348: 50, 269: 40, 247: 40, 264: 50, 466: 60,
            685: 60, 837: 40, 420: 40, 424: 40, 612: 60, 648: 60}
PART_WORDS = {0: "", 30: "SHOULDER", 33: "FOREARM", 34: "WRIST", 35: "KNEE", 37: "ANKLE", 75: "HEAD", 76: "FACE",
              79: "LOWER BACK", 82: "HAND", 83: "FOOT", 84: "TORSO AND ARMS", 92: "FINGER", 93: "TOE"}
DX_WORDS = {46: "ELECTRICAL BURN", 48: "SCALD BURN", 50: "FINGERTIP AMPUTATION", 51: "THERMAL BURN", 52: "CONCUSSION",
            53: "CONTUSION", 57: "FRACTURE", 59: "LACERATION", 62: "CLOSED HEAD INJURY", 63: "PUNCTURE WOUND",
            64: "SPRAIN", 65: "SMOKE INHALATION", 71: "PAIN"}
# Diagnoses and body parts per outcome (the cut and fire rules read the diagnosis).
OUTCOME_DX = {"none": (53, 53, 64, 64, 57, 71, 62), "cut": (59, 59, 59, 59, 63, 50), "fire": (51,),
              "fall": (57, 53, 53, 64, 62, 52), "cut+fall": (59,), "fire+fall": (51,)}
DX_PARTS = {53: (75, 35, 79, 83, 30), 64: (37, 34, 79, 30), 57: (34, 37, 93, 30), 71: (79, 30, 35), 62: (75,),
            52: (75,), 59: (92, 82, 76, 75), 63: (82, 83, 92), 50: (92,), 51: (82, 33, 76), 48: (82, 33, 83),
            46: (82, 92), 65: (0,)}


@dataclass(frozen=True)
class Words:
    """How narratives speak of a product: a noun and, per outcome, what happened ({his}, {part})."""
    noun: str
    fall: tuple[str, ...]
    none: tuple[str, ...] = ()
    cut: tuple[str, ...] = ()
    fire: tuple[str, ...] = ()
    burn: int = 51                # the burn diagnosis: thermal (51), scald (48), electrical (46)


def _w(noun, fall, none=(), cut=(), fire=(), burn=51):
    return Words(noun, tuple(fall), tuple(none), tuple(cut), tuple(fire), burn)


# Generic texts; no word here may name another object (the priors also read narrative keywords
# such as KNIFE, STOVE, CANDLE, CURTAIN, LADDER, BATHTUB) nor, outside falls, say fell/tripped/slipped.
GENERIC = {"none": ("STRUCK {his} {part} ON {noun}", "INJURED {his} {part} MOVING {noun}",
                    "BUMPED {his} {part} AGAINST {noun}"),
           "cut": ("CUT {his} {part} ON {noun}", "CUT {his} {part} ON THE EDGE OF {noun}"),
           "fire": ("BURNED {his} {part} ON {noun}",)}
WORDS = {
    1807: _w("THE FLOOR", ("SLIPPED ON THE WET KITCHEN FLOOR AND FELL", "GLF AT HOME ONTO THE TILE FLOOR",
                           "TRIPPED AND FELL TO THE FLOOR")),
    1842: _w("THE STAIRS", ("FELL DOWN THE STAIRS AT HOME", "MISSED A STEP AND FELL ON THE STAIRS",
                            "SLIPPED ON THE STEPS CARRYING LAUNDRY"), ("STRUCK {his} {part} ON A STEP WALKING UP THE STAIRS",)),
    4076: _w("THE BED", ("ROLLED OUT OF BED AND FELL", "FELL GETTING OUT OF BED"),
             ("INJURED {his} {part} LIFTING A MATTRESS ONTO THE BED FRAME", "STRUCK {his} {part} ON THE BED FRAME")),
    4074: _w("A CHAIR", ("FELL OFF A CHAIR WHILE STANDING ON IT", "CHAIR TIPPED BACK AND PT FELL")),
    4057: _w("THE TABLE", ("TRIPPED AND FELL AGAINST THE TABLE", "FELL AND STRUCK THE CORNER OF THE TABLE"),
             ("STRUCK {his} {part} ON THE CORNER OF THE COFFEE TABLE",)),
    1893: _w("A DOOR", ("TRIPPED ON THE DOOR THRESHOLD AND FELL",),
             ("CAUGHT {his} {part} IN A CLOSING DOOR", "WALKED INTO A DOOR, STRUCK {his} {part}")),
    464: _w("A KITCHEN KNIFE", ("SLIPPED WHILE HOLDING A KITCHEN KNIFE",),
            cut=("CUT {his} {part} WITH A KITCHEN KNIFE WHILE SLICING BAGELS",
                 "WAS CUTTING AN AVOCADO AND THE KNIFE WENT INTO {his} {part}",
                 "STABBED {his} {part} WITH A STEAK KNIFE WHILE WASHING DISHES")),
    611: _w("THE BATHTUB", ("SLIPPED IN THE BATHTUB AND FELL", "FELL GETTING OUT OF THE SHOWER"),
            ("STRUCK {his} {part} ON THE BATHTUB FAUCET",), fire=("HOT SHOWER WATER BURNED {his} {part}",), burn=48),
    679: _w("THE SOFA", ("FELL OFF THE COUCH", "ROLLED OFF THE SOFA AND FELL"),
            ("INJURED {his} {part} MOVING A COUCH",)),
    649: _w("THE TOILET", ("FELL IN THE BATHROOM AND STRUCK THE TOILET", "SLIPPED GETTING OFF THE TOILET"),
            ("INJURED {his} {part} LIFTING THE TOILET LID",)),
    676: _w("THE RUG", ("TRIPPED ON A RUG AND FELL", "CAUGHT FOOT ON THE CARPET AND FELL"),
            ("INJURED {his} {part} ROLLING UP A RUG",)),
    4056: _w("A SHELF", ("FELL CLIMBING ON A SHELF",), ("A TV ON THE CABINET TIPPED ONTO PT, STRUCK {his} {part}",
                                                        "BOOKSHELF TIPPED OVER ONTO {obj}")),
    4078: _w("A LADDER", ("FELL FROM A LADDER WHILE CLEANING GUTTERS", "LADDER COLLAPSED AND PT FELL 4 FT"),
             ("INJURED {his} {part} CARRYING A LADDER",)),
    1864: _w("THE COUNTER", ("FELL AND STRUCK THE KITCHEN COUNTER", "SLIPPED AND HIT THE COUNTERTOP"),
             ("STRUCK {his} {part} ON THE EDGE OF THE COUNTERTOP",)),
    478: _w("A MUG", ("SLIPPED CARRYING A MUG AND FELL",), cut=("A MUG BROKE IN {his} HAND, CUT {his} {part}",),
            fire=("SPILLED HOT COFFEE FROM A MUG ON {his} {part}",), burn=48),
    648: _w("THE SINK", ("SLIPPED BY THE SINK AND FELL",), fire=("HOT TAP WATER IN THE SINK SCALDED {his} {part}",),
            burn=48),
    466: _w("A POT", ("SLIPPED CARRYING A POT OF HOT WATER AND FELL",),
            fire=("SPILLED A POT OF BOILING WATER ON {his} {part}", "TOUCHED A HOT FRYING PAN"), burn=48),
    612: _w("A THROW RUG", ("TRIPPED OVER A THROW RUG AND FELL", "SLIPPED ON A DOORMAT AND FELL")),
    264: _w("THE MICROWAVE", ("SLIPPED CARRYING A BOWL FROM THE MICROWAVE",),
            fire=("HOT SOUP FROM THE MICROWAVE SPILLED ON {his} {part}",), burn=48),
    666: _w("A TOWEL", ("SLIPPED ON A TOWEL ON THE BATHROOM FLOOR AND FELL", "TRIPPED OVER A BEACH TOWEL AND FELL"),
            ("WAS SNAPPED WITH A WET TOWEL, INJURED {his} {part}", "INJURED {his} {part} WRINGING OUT A TOWEL"),
            ("CUT {his} {part} ON A BROKEN PLATE WRAPPED IN A TOWEL",), ("HOT TOWEL FROM THE DRYER BURNED {his} {part}",)),
    420: _w("SCISSORS", ("FELL WHILE RUNNING WITH SCISSORS",), cut=("CUT {his} {part} WITH SCISSORS OPENING A PACKAGE",)),
    837: _w("A WIRE", ("TRIPPED OVER A WIRE AND FELL",), cut=("CUT {his} {part} ON A SHARP WIRE",)),
    463: _w("A CANDLE", ("FELL REACHING FOR A CANDLE",), ("STRUCK {his} {part} ON A CANDLE HOLDER",),
            ("GLASS CANDLE HOLDER BROKE, CUT {his} {part}",),
            ("HOT WAX FROM A CANDLE SPILLED ON {his} {part}", "HAIR CAUGHT FIRE FROM A LIT CANDLE")),
    617: _w("THE CURTAINS", ("FELL WHILE HANGING CURTAINS",), ("PULLED DOWN THE CURTAIN ROD ONTO {his} {part}",),
            fire=("CURTAINS CAUGHT FIRE, BURNED {his} {part} PULLING THEM DOWN",)),
    685: _w("AN EXTENSION CORD", ("TRIPPED OVER AN EXTENSION CORD AND FELL",),
            fire=("EXTENSION CORD SPARKED, BURNED {his} {part}",), burn=46),
    279: _w("THE GAS STOVE", ("FELL AGAINST THE STOVE",), ("STRUCK {his} {part} ON THE OVEN DOOR",
                                                           "INJURED {his} {part} MOVING THE STOVE"),
            fire=("BURNED {his} {part} ON A HOT GAS STOVE BURNER WHILE COOKING", "TOUCHED THE OVEN RACK WHILE BAKING")),
    278: _w("THE ELECTRIC STOVE", ("FELL AGAINST THE STOVE",), ("STRUCK {his} {part} ON THE OVEN DOOR",),
            fire=("TOUCHED THE HOT ELECTRIC STOVE COIL WITH {his} {part}",)),
    348: _w("A SPACE HEATER", ("TRIPPED OVER A SPACE HEATER AND FELL",),
            fire=("{part} TOUCHED A PORTABLE SPACE HEATER WHILE SLEEPING",)),
    269: _w("AN ELECTRIC KETTLE", ("SLIPPED CARRYING AN ELECTRIC KETTLE",),
            fire=("SPILLED BOILING WATER FROM AN ELECTRIC KETTLE ON {his} {part}",), burn=48),
    247: _w("A CLOTHES IRON", ("TRIPPED OVER THE IRON CORD AND FELL",),
            fire=("TOUCHED A HOT CLOTHES IRON WHILE IRONING A SHIRT",)),
    424: _w("A DRINKING GLASS", ("SLIPPED CARRYING A DRINKING GLASS AND FELL",),
            cut=("DRINKING GLASS BROKE IN {his} HAND, CUT {his} {part}",)),
}


@dataclass(frozen=True)
class Pair:
    """A scenario with two products whose outcome mix differs from the products' own (the context)."""
    products: tuple[int, int]
    weight: float                                  # reports per 10,000 in the demo export
    mix: tuple[float, ...]                         # shares of OUTCOMES
    texts: dict                                    # outcome -> narrative events
    ignites: float = 0.0                           # share of its fire reports with something on fire
    burn: int = 51


# Context pairs (too rare in the 10,000 sample to calibrate: designed to carry the demo's context).
PAIRS = (
    Pair((666, 279), 110, (0.15, 0.00, 0.80, 0.00, 0.00, 0.05), {
        "fire": ("DISH TOWEL CAUGHT FIRE ON THE GAS STOVE, BURNED {his} {part} PUTTING IT OUT",
                 "KITCHEN TOWEL LEFT NEAR THE STOVE BURNER IGNITED, BURNED {his} {part}"),
        "none": ("STRUCK {his} {part} ON THE STOVE HOOD HANGING A DISH TOWEL",),
        "fire+fall": ("TOWEL ON THE STOVE CAUGHT FIRE, PT SLIPPED AND FELL RUNNING FROM IT",)}, ignites=0.8),
    Pair((666, 278), 40, (0.20, 0.00, 0.80, 0.00, 0.00, 0.00), {
        "fire": ("TOWEL TOUCHED THE ELECTRIC STOVE COIL AND CAUGHT FIRE, BURNED {his} {part}",),
        "none": ("INJURED {his} {part} REACHING OVER THE STOVE FOR A TOWEL",)}, ignites=0.7),
    Pair((676, 1842), 120, (0.05, 0.00, 0.00, 0.85, 0.10, 0.00), {
        "fall": ("TRIPPED ON A RUG AT THE TOP OF THE STAIRS AND FELL DOWN SEVERAL STEPS",
                 "SLIPPED ON THE CARPET RUNNER ON THE STAIRS"),
        "cut+fall": ("TRIPPED ON THE RUG ON THE STAIRS AND FELL, HIT THE BANISTER",),
        "none": ("INJURED {his} {part} LAYING CARPET ON THE STAIRS",)}),
    Pair((464, 1864), 50, (0.03, 0.87, 0.00, 0.00, 0.10, 0.00), {
        "cut": ("REACHED FOR A KNIFE LEFT AT THE EDGE OF THE COUNTER AND CUT {his} {part}",
                "KNIFE SLID OFF THE COUNTERTOP AND CUT {his} {part}"),
        "cut+fall": ("SLIPPED AGAINST THE COUNTER WHILE HOLDING A KNIFE, CUT {his} {part}",),
        "none": ("STRUCK {his} {part} ON THE COUNTER WHILE PUTTING A KNIFE AWAY",)}),
    Pair((685, 1807), 70, (0.05, 0.00, 0.05, 0.80, 0.10, 0.00), {
        "fall": ("TRIPPED OVER AN EXTENSION CORD ACROSS THE FLOOR AND FELL",
                 "CAUGHT FOOT ON A POWER CORD ON THE FLOOR AND FELL"),
        "cut+fall": ("TRIPPED ON AN EXTENSION CORD AND FELL TO THE FLOOR, HIT A DOOR FRAME",),
        "fire": ("EXTENSION CORD UNDER THE RUG OVERHEATED, BURNED {his} {part}",),
        "none": ("INJURED {his} {part} PULLING AN EXTENSION CORD FROM UNDER THE FURNITURE",)}, burn=46),
    Pair((837, 1807), 50, (0.05, 0.00, 0.00, 0.85, 0.10, 0.00), {
        "fall": ("TRIPPED OVER A LAMP WIRE ACROSS THE FLOOR AND FELL", "CAUGHT FOOT IN A CABLE ON THE FLOOR AND FELL"),
        "cut+fall": ("TRIPPED ON A WIRE AND FELL TO THE FLOOR",),
        "none": ("INJURED {his} {part} CRAWLING ON THE FLOOR TO PLUG IN A WIRE",)}),
    Pair((463, 617), 60, (0.10, 0.00, 0.85, 0.00, 0.00, 0.05), {
        "fire": ("CANDLE TIPPED OVER AND SET THE CURTAIN ON FIRE, BURNED {his} {part} PUTTING IT OUT",
                 "CURTAINS CAUGHT FIRE FROM A CANDLE ON THE WINDOWSILL, BURNED {his} {part}"),
        "fire+fall": ("CANDLE SET THE CURTAINS ON FIRE, PT TRIPPED AND FELL ESCAPING",),
        "none": ("STRUCK {his} {part} ON THE CURTAIN ROD LIGHTING A CANDLE",)}, ignites=0.9),
    Pair((463, 4057), 40, (0.25, 0.05, 0.70, 0.00, 0.00, 0.00), {
        "fire": ("CANDLE ON THE DINING TABLE IGNITED A NAPKIN, BURNED {his} {part}",),
        "cut": ("GLASS CANDLE HOLDER BROKE ON THE TABLE, CUT {his} {part}",),
        "none": ("STRUCK {his} {part} ON THE TABLE REACHING FOR A CANDLE",)}, ignites=0.6),
    Pair((348, 685), 40, (0.15, 0.00, 0.75, 0.10, 0.00, 0.00), {
        "fire": ("SPACE HEATER PLUGGED INTO AN EXTENSION CORD OVERHEATED AND CAUGHT FIRE, BURNED {his} {part}",
                 "EXTENSION CORD TO THE PORTABLE HEATER SPARKED, BURNED {his} {part}"),
        "fall": ("TRIPPED OVER THE SPACE HEATER EXTENSION CORD AND FELL",),
        "none": ("INJURED {his} {part} MOVING A SPACE HEATER AND ITS CORD",)}, ignites=0.6, burn=46),
    Pair((466, 279), 50, (0.20, 0.00, 0.75, 0.00, 0.00, 0.05), {
        "fire": ("POT OF HOT WATER ON THE STOVE SPILLED ONTO {his} {part}", "GREASE IN A PAN ON THE STOVE SPLATTERED ON {his} {part}"),
        "fire+fall": ("SLIPPED AT THE STOVE AND SPILLED A POT OF BOILING WATER ON {his} {part}",),
        "none": ("INJURED {his} {part} LIFTING A HEAVY POT OFF THE STOVE",)}, burn=48),
    Pair((424, 648), 40, (0.15, 0.80, 0.00, 0.00, 0.05, 0.00), {
        "cut": ("DRINKING GLASS BROKE IN THE SINK WHILE WASHING IT, CUT {his} {part}",),
        "cut+fall": ("SLIPPED AT THE SINK, A DRINKING GLASS BROKE AND CUT {his} {part}",),
        "none": ("STRUCK {his} {part} ON THE SINK REACHING FOR A GLASS",)}),
    Pair((4074, 4057), 60, (0.15, 0.10, 0.00, 0.50, 0.25, 0.00), {
        "fall": ("FELL FROM A CHAIR AND STRUCK THE EDGE OF THE TABLE",),
        "cut+fall": ("FELL OFF A CHAIR AND HIT THE TABLE EDGE",),
        "cut": ("CUT {his} {part} ON THE TABLE EDGE PUSHING IN A CHAIR",),
        "none": ("STRUCK {his} {part} ON THE TABLE GETTING UP FROM A CHAIR",)}),
    Pair((4076, 1807), 90, (0.10, 0.00, 0.00, 0.80, 0.10, 0.00), {
        "fall": ("FELL OUT OF BED ONTO THE HARDWOOD FLOOR",), "cut+fall": ("ROLLED OUT OF BED, FELL AND HIT THE FLOOR",),
        "none": ("INJURED {his} {part} PUSHING THE BED ACROSS THE FLOOR",)}),
    Pair((4078, 1807), 50, (0.05, 0.00, 0.00, 0.85, 0.10, 0.00), {
        "fall": ("LADDER SLID ON THE FLOOR AND {sub} FELL",), "cut+fall": ("FELL FROM A LADDER ONTO THE FLOOR",),
        "none": ("INJURED {his} {part} SETTING A LADDER ON THE FLOOR",)}),
    Pair((649, 1807), 40, (0.10, 0.00, 0.00, 0.75, 0.15, 0.00), {
        "fall": ("SLIPPED ON THE BATHROOM FLOOR AND STRUCK THE TOILET",), "cut+fall": ("FELL OFF THE TOILET ONTO THE FLOOR",),
        "none": ("INJURED {his} {part} GETTING UP FROM THE TOILET",)}),
    Pair((612, 1807), 50, (0.05, 0.00, 0.00, 0.85, 0.10, 0.00), {
        "fall": ("TRIPPED OVER A THROW RUG AND FELL TO THE FLOOR", "SLIPPED ON A DOORMAT ONTO THE TILE FLOOR"),
        "cut+fall": ("SLIPPED ON A THROW RUG AND FELL TO THE FLOOR",),
        "none": ("INJURED {his} {part} SHAKING OUT A DOORMAT",)}),
)
YEARS = (2019, 2023)


@dataclass(frozen=True)
class _Scenario:
    products: tuple[int, ...]
    weight: float
    mix: np.ndarray
    texts: dict
    ignites: float
    burn: int


def scenarios() -> tuple[_Scenario, ...]:
    """Single-product scenarios from SAMPLE_MIX (weights boosted by DEMO_MIN), then the PAIRS."""
    out = []
    for code, (per_10k, mix) in SAMPLE_MIX.items():
        words = WORDS[code]
        texts = {"fall": words.fall, "none": words.none or GENERIC["none"], "cut": words.cut or GENERIC["cut"],
                 "fire": words.fire or GENERIC["fire"]}
        texts = {k: tuple(t.replace("{noun}", words.noun) for t in v) for k, v in texts.items()}
        out.append(_Scenario((code,), max(per_10k, DEMO_MIN.get(code, 0)), _normalised(mix), texts, 0.0, words.burn))
    for pair in PAIRS:
        out.append(_Scenario(pair.products, pair.weight, _normalised(pair.mix), pair.texts, pair.ignites, pair.burn))
    return tuple(out)


def _normalised(mix) -> np.ndarray:
    mix = np.asarray(mix, dtype=float)
    return mix / mix.sum()


def write_neiss_export(path, n_reports: int = 3000, seed: int = 0, style: str = "yearly",
                       malformed: bool = True) -> Path:
    """Write ``n_reports`` NEISS-style records to ``path``; the same arguments give the same bytes."""
    if style not in ("yearly", "decoded"):
        raise ValueError(f"style must be 'yearly' or 'decoded', not {style!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    table = scenarios()
    weights = np.array([s.weight for s in table], dtype=float)
    picks = rng.choice(len(table), size=n_reports, p=weights / weights.sum())
    cum = np.cumsum(np.stack([s.mix for s in table]), axis=1)
    outcome_ix = np.minimum((rng.random(n_reports)[:, None] > cum[picks]).sum(axis=1), len(OUTCOMES) - 1)
    ages = np.where(rng.random(n_reports) < 0.08, rng.integers(201, 224, n_reports), rng.integers(2, 95, n_reports))
    sexes = rng.integers(1, 3, n_reports)
    days = rng.integers(0, (dt.date(YEARS[1], 12, 31) - dt.date(YEARS[0], 1, 1)).days + 1, n_reports)
    choice = rng.random((n_reports, 8))
    strata, psus, weights_out = rng.choice(list("CSLMV"), n_reports), rng.integers(1, 100, n_reports), rng.uniform(4, 100, n_reports)
    yearly = style == "yearly"
    tsv = path.suffix.lower() == ".tsv"
    start = dt.date(YEARS[0], 1, 1)
    bad_rows = _malformed_rows(n_reports, rng) if malformed else {}

    def label(names: dict, code: int) -> str:
        return str(code) if yearly else names[code]

    with open(path, "w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, delimiter="\t" if tsv else ",", lineterminator="\n",
                            quoting=csv.QUOTE_NONE if tsv else csv.QUOTE_MINIMAL, escapechar="\\" if tsv else None)
        writer.writerow([*HEADER, MARKER_COLUMN])          # the marker: ingest records the batch as synthetic
        for i in range(n_reports):
            s = table[picks[i]]
            c = choice[i]
            sex, age = int(sexes[i]), int(ages[i])
            date = start + dt.timedelta(days=int(days[i]))
            case = f"{date:%y}{i + 1:07d}"
            if i == 0:
                first_case = case
            diagnosis, body_part, fire, narrative = _event(s, OUTCOMES[outcome_ix[i]], c, age, sex)
            products = list(s.products) + [0] * (3 - len(s.products))
            row = [
                case,
                date.strftime("%m/%d/%Y") if yearly else date.isoformat(),
                str(age), label(SEX, sex), label(RACE, (0, 1, 1, 2, 4)[int(c[1] * 5)]), "", label(HISPANIC, (0, 2, 2, 1)[int(c[2] * 4)]),
                label(BODY_PARTS, body_part), label(DIAGNOSES, diagnosis), "", "", "", "",
                label(DISPOSITION, 1 if c[5] < 0.93 else 4), label(LOCATION, 1), label(FIRE, fire),
                *[("0" if not p else str(p)) if yearly else ("0" if not p else PRODUCTS[p]) for p in products],
                label(ALC_DRUG, 0), label(ALC_DRUG, 0), narrative, str(strata[i]), str(int(psus[i])), f"{weights_out[i]:.4f}",
                MARKER_VALUE,
            ]
            if i in bad_rows:
                row = _spoil(bad_rows[i], row, yearly, first_case)
            writer.writerow(row)
    return path


def _event(s: _Scenario, outcome: str, c: np.ndarray, age: int, sex: int) -> tuple[int, int, int, str]:
    """Diagnosis, body part, fire involvement and narrative of one report, consistent with ``outcome``."""
    def pick(options, u):
        return options[min(int(u * len(options)), len(options) - 1)]

    fire = 0
    if outcome in ("fire", "fire+fall"):
        burning = c[6] < s.ignites
        fire = pick((1, 2, 3), c[7]) if burning else 0
        diagnosis = 65 if burning and c[4] < 0.15 else s.burn
    else:
        diagnosis = pick(OUTCOME_DX[outcome], c[4])
    body_part = pick(DX_PARTS[diagnosis], c[3])
    texts = s.texts.get(outcome)
    if not texts and outcome == "cut+fall":          # a fall in which the patient was cut
        texts = tuple(t + ", CUT {his} {part}" for t in s.texts["fall"])
    elif not texts and outcome == "fire+fall":
        texts = tuple(t + " AND BURNED {his} {part}" for t in s.texts["fall"])
    elif not texts:
        texts = tuple(t.replace("{noun}", "IT") for t in GENERIC[outcome if outcome in GENERIC else "none"])
    part = PART_WORDS[body_part] or "ARM"
    event = pick(texts, c[0]).format(his="HIS" if sex == 1 else "HER", sub="HE" if sex == 1 else "SHE",
                                     obj="HIM" if sex == 1 else "HER", part=part)
    who = f"{age - 200}MO" if age > 200 else f"{age}YO"
    dx = DX_WORDS[diagnosis] + (f" {PART_WORDS[body_part]}" if PART_WORDS[body_part] else "")
    return diagnosis, body_part, fire, f"{who}{'M' if sex == 1 else 'F'} {event} DX {dx}"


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
