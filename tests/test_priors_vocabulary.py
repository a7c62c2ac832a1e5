"""The default vocabulary and its validation, and the coverage report."""
from __future__ import annotations

import csv

import pytest
from hypothesis import given, settings, strategies as st

from priors.coverage import vocabulary_coverage
from priors.vocabulary import DEFAULT_PATH, HAZARD_TYPES, HAZARDS_PATH, load_vocabulary
from priors_fakes import make_warehouse, write_vocabulary
from warehouse.errors import UserError

HAZARDS = ["knife", "scissor", "stove", "oven", "microwave", "toaster", "tea kettle", "clothing iron", "heater",
           "fireplace", "candle", "matchbox", "towel", "curtain", "blanket", "clothes", "paper", "wire", "cables",
           "ladder", "stairs", "rug", "floor mat", "floor", "bathtub", "chair", "stool", "bed", "table", "glass",
           "bottle", "door", "window", "counter"]


def test_default_vocabulary_is_valid_and_covers_the_hazards():
    vocab = load_vocabulary()
    assert vocab.path == DEFAULT_PATH and len(vocab.sha256) == 64
    assert len(vocab.objects) >= 80
    assert set(HAZARDS) <= set(vocab.objects)
    kinds = {m for _, m, _ in vocab.rows}
    assert kinds == {"product_code", "product_keyword", "narrative_keyword"}
    codes = {(o, v) for o, m, v in vocab.rows if m == "product_code"}
    assert {("knife", "464"), ("candle", "463"), ("towel", "666"), ("ladder", "618"), ("stairs", "1842"), ("stove", "279")} <= codes
    assert ("knife", "product_keyword", "包丁") in vocab.rows
    by_code: dict[str, set] = {}
    for o, v in codes:
        by_code.setdefault(v, set()).add(o)
    assert all(len(objs) == 1 for objs in by_code.values()), "a product code mapped to two objects would fake pairs"


def test_names_are_nyu_classes_and_codes_are_real_neiss_products(nyu_classes, neiss_codes):
    names = set((nyu_classes / "nyu894_names.txt").read_text().splitlines())
    vocab = load_vocabulary()
    assert set(vocab.objects) <= names
    with open(neiss_codes, encoding="utf-8") as f:
        prod = {int(r["Starting value for format"]) for r in csv.DictReader(f) if r["Format name"].strip() == "PROD"}
    assert {int(v) for _, m, v in vocab.rows if m == "product_code"} <= prod


@pytest.mark.parametrize("text, message", [
    ("obj,kind,value\nknife,product_code,464\n", "header"),
    ("object,match,value\nknife,product_colour,464\n", "line 2: match 'product_colour'"),
    ("object,match,value\nknife,product_code,knives\n", "line 2: product code 'knives' is not an integer"),
    ("object,match,value\nknife,product_code,464\nknife,product_code,464\n", "line 3 repeats line 2"),
    ("object,match,value\nknife,product_code\n", "line 2: expected 3 fields"),
    ("object,match,value\n,product_code,464\n", "must not be empty"),
    ("object,match,value\n", "no entries"),
])
def test_a_bad_vocabulary_is_a_user_error(tmp_path, text, message):
    path = tmp_path / "v.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(UserError, match=message):
        load_vocabulary(path)


def test_missing_and_non_utf8_vocabulary(tmp_path):
    with pytest.raises(UserError, match="does not exist"):
        load_vocabulary(tmp_path / "absent.csv")
    path = tmp_path / "sjis.csv"
    path.write_bytes("object,match,value\nknife,product_keyword,包丁\n".encode("cp932"))
    with pytest.raises(UserError, match="not UTF-8"):
        load_vocabulary(path)


def test_coverage_report(tmp_path):
    db = tmp_path / "w.duckdb"
    make_warehouse(db, [
        {"id": "a", "products": [464], "types": ["cut"]},
        {"id": "b", "products": [(1205, "BASKETBALL"), 464]},
        {"id": "c", "products": [(1205, "BASKETBALL")]},
        {"id": "d", "products": [(1205, "BASKETBALL")]},
        {"id": "e", "products": ["SOMETHING NEW"]},
    ])
    vocab = write_vocabulary(tmp_path / "v.csv", [("knife", "product_code", "464"), ("stove", "product_code", "279")])
    classes = tmp_path / "classes.txt"
    classes.write_text("knife\nstove\nsofa\n")
    out = vocabulary_coverage(db, vocab, classes=classes)
    assert (out["reports"], out["mapped_reports"]) == (5, 2) and out["mapped_share"] == pytest.approx(0.4)
    assert out["unmapped_products"] == [{"product_code": 1205, "product_name": "BASKETBALL", "reports": 2},
                                        {"product_code": None, "product_name": "SOMETHING NEW", "reports": 1}]
    assert out["objects_without_reports"] == ["stove"]
    assert out["classes_not_in_vocabulary"] == ["sofa"]


def _objects_by_name(tmp_path, vocab, names: list[str]) -> dict[str, set[str]]:
    """What the build's own SQL maps each product name to, the name alone (no code, no narrative)."""
    from priors.inputs import connect_warehouse, select_inputs

    db = tmp_path / "names.duckdb"
    make_warehouse(db, [{"id": str(i), "products": [name]} for i, name in enumerate(names)])
    con = connect_warehouse(db)
    try:
        select_inputs(con, vocab)
        rows = con.execute("select report_id, object from report_objects").fetchall()
    finally:
        con.close()
    out: dict[str, set[str]] = {name: set() for name in names}
    for rid, obj in rows:
        out[names[int(rid)]].add(obj)
    return out


def _official_labels(neiss_codes) -> dict[int, str]:
    """NEISS_FMT PROD: code -> label without its '464 - ' prefix."""
    with open(neiss_codes, encoding="utf-8") as f:
        return {int(r["Starting value for format"]): r["Format value label"].split(" - ", 1)[-1].strip()
                for r in csv.DictReader(f) if r["Format name"].strip() == "PROD"}


@pytest.mark.parametrize("types", [None, HAZARD_TYPES], ids=["default", "with-hazards"])
def test_each_product_keyword_maps_to_its_own_object_only(tmp_path, types):
    """One object per product, for names: a keyword never sits under two objects, and a product
    named exactly like a keyword maps to that keyword's object alone (nested labels included)."""
    vocab = load_vocabulary(types=types)
    keywords: dict[str, set[str]] = {}
    for o, m, v in vocab.rows:
        if m == "product_keyword":
            keywords.setdefault(v.lower(), set()).add(o)
    assert all(len(objs) == 1 for objs in keywords.values()), "a keyword under two objects would fake pairs"
    names = [v for _, m, v in vocab.rows if m == "product_keyword"]
    mapped = _objects_by_name(tmp_path, vocab, names)
    wrong = {name: objs for name, objs in mapped.items() if objs != keywords[name.lower()]}
    assert not wrong


def test_longer_keyword_wins_over_the_one_it_contains(tmp_path):
    path = tmp_path / "v.csv"
    path.write_text('object,match,value\noven,product_keyword,"OVENS, NOT SPECIFIED"\n'
                    'stove,product_keyword,"RANGES OR OVENS, NOT SPECIFIED"\n'
                    "knife,product_keyword,KNIVES\nfork,product_keyword,FORKS\n", encoding="utf-8")
    vocab = load_vocabulary(path)
    mapped = _objects_by_name(tmp_path, vocab, ["Ranges or ovens, not specified", "ovens, not specified",
                                                "KNIVES AND FORKS"])
    assert mapped == {"Ranges or ovens, not specified": {"stove"}, "ovens, not specified": {"oven"},
                      "KNIVES AND FORKS": {"fork", "knife"}}


@pytest.mark.parametrize("types", [None, HAZARD_TYPES], ids=["default", "with-hazards"])
def test_every_code_has_its_official_label_under_the_same_object(neiss_codes, types):
    labels = _official_labels(neiss_codes)
    vocab = load_vocabulary(types=types)
    keywords = {(o, v.lower()) for o, m, v in vocab.rows if m == "product_keyword"}
    codes = {(o, int(v)) for o, m, v in vocab.rows if m == "product_code"}
    assert not [(o, c, labels[c]) for o, c in codes if (o, labels[c].lower()) not in keywords]
    by_label: dict[str, set[str]] = {}
    for o, c in codes:
        by_label.setdefault(labels[c].lower(), set()).add(o)
    official = {label.lower() for label in labels.values()}
    stray = [(o, k) for o, k in keywords if k in official and by_label.get(k) != {o}]
    assert not stray, "a keyword that is an official label must belong to a code mapped to the same object"


@pytest.mark.parametrize("types", [None, HAZARD_TYPES], ids=["default", "with-hazards"])
def test_official_labels_alone_map_every_product_as_its_code_does(tmp_path, neiss_codes, types):
    """What a decoded export ingested without --codes gets: each official label, as a name, maps to
    the object of its code and nothing else; labels of unmapped codes map to nothing."""
    labels = _official_labels(neiss_codes)
    vocab = load_vocabulary(types=types)
    code_object = {int(v): o for o, m, v in vocab.rows if m == "product_code"}
    expected: dict[str, set[str]] = {}
    for code, label in labels.items():
        expected.setdefault(label, set()).update({code_object[code]} if code in code_object else set())
    names = sorted(expected)
    mapped = _objects_by_name(tmp_path, vocab, names)
    assert {n: o for n, o in mapped.items() if o != expected[n]} == {}


def test_ovens_showers_and_oven_mitts_map_one_object_per_product(tmp_path):
    """A product that is a range OR an oven stays `stove`; oven-only products are `oven`, and
    microwaves and toaster ovens their own NYU classes. NEISS never separates a shower from a
    bathtub, so those products stay `bathtub`; the NYU shower classes come from Japanese names."""
    vocab = load_vocabulary()
    codes = {v: o for o, m, v in vocab.rows if m == "product_code"}
    assert {c: codes[c] for c in ("279", "281", "259", "261", "266", "264", "216", "611", "4030", "617", "436")} == {
        "279": "stove", "281": "stove", "259": "stove", "261": "oven", "266": "oven", "264": "microwave",
        "216": "toaster oven", "611": "bathtub", "4030": "bathtub", "617": "curtain", "436": "oven mitt"}
    names = ["RANGES OR OVENS, NOT SPECIFIED", "OVENS, NOT SPECIFIED", "MICROWAVE OVENS", "BATHTUBS OR SHOWERS",
             "POTHOLDERS, OVEN MITTS OR HOT PADS", "シャワーカーテン", "カーテン", "シャワーヘッド", "鍋つかみ", "鍋"]
    assert _objects_by_name(tmp_path, vocab, names) == {
        "RANGES OR OVENS, NOT SPECIFIED": {"stove"}, "OVENS, NOT SPECIFIED": {"oven"}, "MICROWAVE OVENS": {"microwave"},
        "BATHTUBS OR SHOWERS": {"bathtub"}, "POTHOLDERS, OVEN MITTS OR HOT PADS": {"oven mitt"},
        "シャワーカーテン": {"shower curtain"}, "カーテン": {"curtain"}, "シャワーヘッド": {"shower head"},
        "鍋つかみ": {"oven mitt"}, "鍋": {"pot"}}


_TEXT = "ab .|*+?()[]{}^$\\-é\u0130ß\n"


@settings(max_examples=300, deadline=None)
@given(terms=st.lists(st.text(_TEXT, min_size=1, max_size=4), max_size=5),
       texts=st.lists(st.text(_TEXT, max_size=12), min_size=1, max_size=8))
def test_any_term_pattern_matches_exactly_the_texts_that_contain_a_term(terms, texts):
    """report_objects.sql's narrative prefilter keeps exactly the narratives the keyword join can match."""
    import duckdb

    from priors.inputs import any_term_pattern

    con = duckdb.connect()
    pattern = any_term_pattern(terms)
    got = [bool(r[0]) for r in con.execute("select regexp_matches(t, $p) from unnest($texts) as u(t)",
                                           {"p": pattern, "texts": texts}).fetchall()]
    assert got == [any(term in text for term in terms) for text in texts]


def test_hazard_objects_join_only_when_a_build_names_a_new_type():
    """The default vocabulary (cut, fire, fall) stays what it was, bytes and sha256; naming a hazard
    type joins vocabulary_hazards.csv: medicine, batteries, more cleaning products, narrative
    keywords for buckets, blind cords, TVs and dressers, with every code still mapping one object."""
    default = load_vocabulary()
    assert load_vocabulary(types=("cut", "fire", "fall")) == default
    joined = load_vocabulary(types=("cut", "fire", "fall", "poisoning"))
    assert joined.sha256 != default.sha256 and joined.parts == (DEFAULT_PATH, HAZARDS_PATH)
    assert set(default.rows) < set(joined.rows)
    assert {"medicine", "battery"} <= set(joined.objects) - set(default.objects)
    assert {("medicine", "product_code", "1931"), ("battery", "product_code", "884"), ("cleaner", "product_code", "929"),
            ("blinds", "narrative_keyword", "BLIND CORD"), ("television", "narrative_keyword", "TV FELL")} <= set(joined.rows)
    by_code: dict[str, set] = {}
    for o, m, v in joined.rows:
        if m == "product_code":
            by_code.setdefault(v, set()).add(o)
    assert all(len(objs) == 1 for objs in by_code.values())
