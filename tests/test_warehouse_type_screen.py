"""The regex screen of insert_types.sql (``ingest._screen``): one pass of a type's alternation of
patterns and ``unless`` regexes decides where its pattern rules are tried; the types must be
exactly those that trying every rule gives."""
from __future__ import annotations

from pathlib import Path

from tests.warehouse_helpers import neiss_row, query, write_rows
from warehouse import ingest
from warehouse.ingest import ingest_files
from warehouse.profiles import PROFILE_DIR

RULES = '''
[[rules]]
type = "tipover"
name = "p1"
columns = ["narrative"]
pattern = 'A B'
unless = 'X'
case_sensitive = true

[[rules]]
type = "tipover"
name = "d57"
columns = ["diagnosis"]
in = ["57"]

[[rules]]
type = "tipover"
name = "p3"
columns = ["narrative"]
pattern = 'ZZZ'

[[rules]]
type = "poisoning"
name = "q1"
columns = ["narrative"]
pattern = 'Q Q'
unless = 'Y'

[[rules]]
type = "poisoning"
name = "q2"
columns = ["narrative"]
pattern = 'WWW'
'''

CASES = [   # (diagnosis, narrative, the tipover rule that must fire first or None, the poisoning one)
    ("00", "AXB", "p1", None),      # only once `unless` has replaced X by a space: the screen must let it through
    ("00", "A B", "p1", None),
    ("00", "a b", None, None),      # p1 is case-sensitive
    ("57", "NOTHING", "d57", None),  # screened out: the type's other rules still fire
    ("00", "zzz", "p3", None),      # p3 is case-insensitive inside the alternation
    ("57", "ZZZ", "d57", None),     # profile order holds across the screen
    ("57", "AXB QYQ", "p1", "q1"),  # two types in one report, one only after its `unless`
    ("00", "www", None, "q2"),
    ("00", "NOTHING", None, None),
]


def _profile(tmp_path: Path) -> Path:
    text = (PROFILE_DIR / "neiss.toml").read_text(encoding="utf-8").split("[[rules]]")[0]
    path = tmp_path / "screened.toml"
    path.write_text(text.rstrip() + "\n" + RULES, encoding="utf-8")
    return path


def _rules(tmp_path: Path, name: str) -> list[tuple]:
    rows = [neiss_row(case=f"3000000{i:02d}", diagnosis=d, narrative=n) for i, (d, n, *_) in enumerate(CASES)]
    data = write_rows(tmp_path / f"{name}.csv", rows)
    db = tmp_path / f"{name}.duckdb"
    ingest_files(db, [data], str(_profile(tmp_path)))
    return query(db, "select report_id, accident_type, rule from report_types order by all")


def _expected() -> list[tuple]:
    return sorted((f"3000000{i:02d}", accident_type, rule) for i, (_, _, *rules) in enumerate(CASES)
                  for accident_type, rule in zip(("tipover", "poisoning"), rules) if rule)


def test_the_screen_gives_the_types_that_every_rule_gives(tmp_path, monkeypatch):
    screens = []
    real = ingest._screen
    monkeypatch.setattr(ingest, "_screen", lambda *a: screens.append(real(*a)) or screens[-1])
    assert _rules(tmp_path, "screened") == _expected()
    assert screens and screens[0] is not None            # the screen was used
    monkeypatch.setattr(ingest, "_screen", lambda *a: None)
    assert _rules(tmp_path, "unscreened") == _expected()


def test_rare_types_share_a_screen_and_still_give_what_every_rule_gives(tmp_path, monkeypatch):
    monkeypatch.setattr(ingest, "RARE_SHARE", 1.0)      # in a small file every type is frequent: call them rare
    rare = []
    real = ingest._rare
    monkeypatch.setattr(ingest, "_rare", lambda *a: rare.append(real(*a)) or rare[-1])
    assert _rules(tmp_path, "shared") == _expected()
    assert rare == [{1, 2}]


def test_an_alternation_that_re2_refuses_falls_back_to_every_rule(tmp_path, monkeypatch):
    real = ingest.read_sql
    monkeypatch.setattr(ingest, "read_sql", lambda name: "select regexp_matches('', '(')"
                        if name == "ingest/regex_compiles.sql" else real(name))
    assert _rules(tmp_path, "fallback") == _expected()
