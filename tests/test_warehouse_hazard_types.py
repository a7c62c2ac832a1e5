"""The five hazard types of the NEISS profiles (tipover, poisoning, choking, drowning, shock) and
``ingest --reclassify`` (type loaded batches again from what the warehouse keeps)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from tests.warehouse_helpers import neiss_row, query, write_rows
from warehouse.backfill import backfill_fields
from warehouse.errors import UserError
from warehouse.ingest import ingest_files
from warehouse.profiles import PROFILE_DIR, load_profile
from warehouse.reclassify import reclassify_batches

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT.parent / "shared" / "data" / "neiss" / "neiss_2017_2021_sample_10000.csv"
NEW_TYPES = ("tipover", "poisoning", "choking", "drowning", "shock")

CASES = [   # (diagnosis code, narrative, the new types it must get)
    ("57", "4 YOM - DRESSER FELL ON PTS HEAD. DX NASAL FX", {"tipover"}),
    ("57", "3 YOF FLAT SCREEN TV FELL ONTO LOWER LEG DX TIBIA FRACTURE", {"tipover"}),
    ("59", "35YOF LAC FOOT- CHILD PULLED DRESSER DOWN ONTO PT FOOT", {"tipover"}),
    ("53", "4YOM HAD TV AND DRESSER FALL ONTOP OF HIM WHILE PLAYING UPSTAIRS", {"tipover"}),
    ("59", "67 YO F DROPPED A TELEVISION ON HER RT LOWER LEG DX LAC LEG", set()),
    ("57", "75 YOM STANDING ON A BENCH TO GET A GLASS ON HIGH SHELF AND FELL ONTO LEG DX FX FEMUR", set()),
    ("53", "50 YO M CHEST PAIN AFTER FALLING ON A CHAIR", set()),
    ("68", "2 YOF FOUND WITH BOTTLE OF PILLS DX INGESTION", {"poisoning"}),
    ("70", "62YOF W/CARBON MONOXIDE POISONING, GENERATOR IN THE BASEMENT", {"poisoning"}),
    ("74", "PT WITH POISON IVY RASH ON ARMS", set()),
    ("41", "3YOM SWALLOWED A COIN FB INGESTION", {"choking"}),
    ("70", "2MOM COSLEEPING, ? FATHER ROLLED AND SUFFOCATED CHILD", {"choking"}),
    ("70", "92YOM TRIPPED OVER CORDS DX VOMITING, ASPIRATION PNEUMONIA", set()),
    ("69", "2YO M FELL INTO POOL DX SUBMERGING INJURY", {"drowning"}),
    ("70", "18MOM FOUND HEAD DOWN IN A BUCKET OF WATER, NEAR DROWNING", {"drowning"}),
    ("67", "34 YO MALE GOT A SHOCK WHILE UNPLUGGING AIR CONDITIONER", {"shock"}),
    ("70", "55 YOM WORKING ON MICROWAVE GOT SHOCKED", {"shock"}),
    ("70", "PT IN SEPTIC SHOCK, DENIES ELECTRIC SHOCK", set()),
]


def _file(tmp_path: Path) -> Path:
    rows = [neiss_row(case=f"2000000{i:02d}", diagnosis=d, narrative=n) for i, (d, n, _) in enumerate(CASES)]
    return write_rows(tmp_path / "hazards.csv", rows)


def _types(db: Path) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for rid, t in query(db, "select report_id, accident_type from report_types"):
        out.setdefault(rid, set()).add(t)
    return out


@pytest.mark.parametrize("profile", ["neiss", "neiss-decoded"])
def test_each_new_type_rule_catches_its_cases_and_not_the_look_alikes(tmp_path, profile):
    prof = load_profile(profile)
    assert set(NEW_TYPES) <= set(prof.types)
    assert {r.type for r in prof.rules} >= set(NEW_TYPES)
    db = tmp_path / "w.duckdb"
    ingest_files(db, [_file(tmp_path)], "neiss")
    got = _types(db)
    for i, (_, narrative, expected) in enumerate(CASES):
        assert got.get(f"2000000{i:02d}", set()) & set(NEW_TYPES) == expected, narrative


def test_ingest_keeps_the_rule_columns_that_reports_do_not(tmp_path):
    db = tmp_path / "w.duckdb"
    ingest_files(db, [_file(tmp_path)], "neiss")
    assert query(db, "select rule_columns from batches") == [(["diagnosis", "fire_involvement"],)]
    assert query(db, "select count(*) from report_rule_values where \"column\" = 'diagnosis'") == [(len(CASES),)]


def _old_profile(tmp_path: Path) -> Path:
    """The neiss profile as it was before the hazard rules: cut, fire, fall only."""
    text = (PROFILE_DIR / "neiss.toml").read_text(encoding="utf-8")
    head = text.split("\n# Hazards beyond the paper's three types")[0]
    path = tmp_path / "old.toml"
    path.write_text(head.replace('types = ["cut", "fire", "fall", "tipover", "poisoning", "choking", "drowning", "shock"]',
                                 'types = ["cut", "fire", "fall"]') + "\n", encoding="utf-8")
    return path


def test_reclassify_gives_what_a_fresh_ingest_gives_and_records_the_profile(tmp_path):
    old = _old_profile(tmp_path)
    data = _file(tmp_path)
    re_db, fresh = tmp_path / "re.duckdb", tmp_path / "fresh.duckdb"
    ingest_files(re_db, [data], str(old))
    assert not any(set(t) & set(NEW_TYPES) for t in _types(re_db).values())
    out = reclassify_batches(re_db, "neiss")
    ingest_files(fresh, [data], "neiss")
    rules = "select report_id, accident_type, rule from report_types order by all"
    assert query(re_db, rules) == query(fresh, rules)
    assert out[0]["types_after"]["tipover"] == 4 and "tipover" not in out[0]["types_before"]
    assert query(re_db, "select profile, profile_sha256 from batches") == [("neiss", load_profile("neiss").sha256)]


def test_reclassify_refuses_a_batch_without_kept_rule_columns_until_backfill(tmp_path):
    db = tmp_path / "w.duckdb"
    data = _file(tmp_path)
    ingest_files(db, [data], str(_old_profile(tmp_path)))
    con_sql = "update batches set rule_columns = null; delete from report_rule_values"
    import duckdb
    con = duckdb.connect(str(db))
    con.execute(con_sql)
    con.close()
    before = query(db, "select * from report_types order by all")
    with pytest.raises(UserError, match="loaded before the warehouse kept rule columns.*--backfill"):
        reclassify_batches(db, "neiss")
    assert query(db, "select * from report_types order by all") == before
    backfill_fields(db, [data], "neiss")
    reclassify_batches(db)                      # the batch's recorded profile (old.toml) ...
    assert query(db, "select * from report_types order by all") == before
    reclassify_batches(db, "neiss")             # ... and the current neiss profile
    assert sum(t == "drowning" for _, t in query(db, "select report_id, accident_type from report_types")) == 2


def test_reclassify_cli(tmp_path):
    from flows.cli import cli as main

    home = tmp_path / "home"
    ingest_files(home / "warehouse.duckdb", [_file(tmp_path)], str(_old_profile(tmp_path)))
    res = CliRunner().invoke(main, ["ingest", "--reclassify", "--profile", "neiss", "--home", str(home), "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["batches"][0]["types_after"]["shock"] == 2
    bad = CliRunner().invoke(main, ["ingest", "--reclassify", "--batch", "9", "--home", str(home)])
    assert bad.exit_code != 0 and "has no batch 9" in bad.output
    wrong = CliRunner().invoke(main, ["ingest", "--batch", "1", "--home", str(home)])
    assert wrong.exit_code != 0 and "--batch is for --reclassify" in wrong.output


@pytest.mark.skipif(not SAMPLE.exists(), reason="the real NEISS sample is not in ../shared/data")
def test_real_sample_counts_per_new_type(tmp_path):
    """The counts docs/warehouse.md gives for the 10,000 sample."""
    db = tmp_path / "w.duckdb"
    ingest_files(db, [SAMPLE], "neiss-decoded")
    counts = dict(query(db, "select accident_type, count(*) from report_types group by all"))
    assert {t: counts.get(t, 0) for t in NEW_TYPES} == {"tipover": 21, "poisoning": 134, "choking": 126,
                                                        "drowning": 10, "shock": 9}
    assert (counts["cut"], counts["fire"], counts["fall"]) == (1747, 191, 4842)


@pytest.mark.parametrize("profile", ["nite", "jikojoho"])
def test_japanese_keyword_rules_for_the_new_types(tmp_path, profile):
    from test_warehouse_formats import NITE_HEADER

    header = NITE_HEADER if profile == "nite" else ["商品名", "危害の程度", "事故概要"]
    accounts = [("テレビ台", "テレビが倒れてきて子どもが下敷きになった。", {"tipover"}),
                ("洗剤", "子どもが洗剤を誤飲した。", {"poisoning"}),
                ("ボタン電池", "幼児がボタン電池を誤飲した。", {"choking", "poisoning"}),
                ("おもちゃ", "子どもが部品を誤飲した。", {"choking"}),
                ("ガス給湯器", "一酸化炭素中毒の症状が出た。", {"poisoning"}),
                ("浴槽", "乳児が浴槽で溺れた。", {"drowning"}),
                ("延長コード", "コードに触れて感電した。", {"shock"}),
                ("椅子", "椅子から転倒した。", {"fall"})]
    rows = []
    for product, account, _ in accounts:
        if profile == "nite":
            rows.append([product, "家庭用品", "軽傷", account, "不明", "G1", "なし"])
        else:
            rows.append([product, "軽傷", account])
    path = tmp_path / "jp.csv"
    path.write_bytes(("\r\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\r\n").encode("cp932"))
    db = tmp_path / "w.duckdb"
    ingest_files(db, [path], profile)
    got: dict[str, set[str]] = {}
    for name, kind in query(db, "select p.product_name, t.accident_type from report_types t "
                                "join report_products p using (source, report_id)"):
        got.setdefault(name, set()).add(kind)
    assert {p: got.get(p, set()) for p, _, _ in accounts} == {p: e for p, _, e in accounts}
