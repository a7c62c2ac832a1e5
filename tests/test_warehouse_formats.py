"""Other sources and containers: NITE cp932, .xlsx workbooks, decoded NEISS with a code table, custom profiles."""
from __future__ import annotations

import datetime as dt

import openpyxl
import pytest

from tests.warehouse_helpers import identity_holds, query, snapshot, write_rows
from warehouse.errors import UserError
from warehouse.ingest import ingest_files
from demo_data.neiss import HEADER

NITE_HEADER = ["品名", "品目", "被害の種類", "事故通知内容", "事故原因", "事故原因区分", "再発防止措置"]
NITE_ROWS = [
    ["電気ストーブ", "家庭用電気製品", "拡大被害", "電気ストーブを使用中、近くの洗濯物に着火し火災が発生した。①", "洗濯物の接触", "E1", "注意喚起"],
    ["包丁", "台所・食卓用品", "重傷", "包丁で野菜を切っていたところ指を切った。", "誤使用", "F1", "なし"],
    ["脚立", "家具・住宅用品", "軽傷", "脚立から転落し、つまずいて負傷した。", "不明", "G1", "なし"],
    ["電気ケトル", "家庭用電気製品", "製品破損", "電源が入らない。", "不明", "G1", "なし"],
    ["包丁", "台所・食卓用品", "重傷", "包丁で野菜を切っていたところ指を切った。", "誤使用", "F1", "なし"],  # same row again
]


@pytest.fixture
def db(tmp_path):
    return tmp_path / "home" / "warehouse.duckdb"


def write_nite(path, rows=NITE_ROWS):
    lines = [",".join(NITE_HEADER)] + [",".join(r) for r in rows]
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode("cp932"))
    return path


def test_nite_cp932_keywords_and_row_hash_ids(tmp_path, db):
    path = write_nite(tmp_path / "nite.csv")
    with pytest.raises(UnicodeEncodeError):
        "①".encode("shift_jis")                  # a character that only cp932 has
    [batch] = ingest_files(db, [path], "nite")
    assert (batch["rows_read"], batch["rows_loaded"], batch["rows_duplicate"], batch["rows_rejected"]) == (5, 4, 1, 0)
    assert batch["source"] == "nite" and batch["products_without_code"] == 4
    ids = [r for (r,) in query(db, "select report_id from reports")]
    assert all(i.startswith("h") and len(i) == 33 for i in ids)
    by_product = {name: set() for (name,) in query(db, "select product_name from report_products")}
    for name, kind in query(db, "select p.product_name, t.accident_type from report_types t "
                                "join report_products p using (source, report_id)"):
        by_product[name].add(kind)
    assert by_product == {"電気ストーブ": {"fire"}, "包丁": {"cut"}, "脚立": {"fall"}, "電気ケトル": set()}
    assert any("①" in n for (n,) in query(db, "select narrative from reports"))
    # the same export again: the same ids, so nothing new even under another file name
    again = tmp_path / "nite_copy.csv"
    again.write_bytes(path.read_bytes() + write_nite(tmp_path / "extra.csv", [NITE_ROWS[3]]).read_bytes().split(b"\r\n", 1)[1])
    [second] = ingest_files(db, [again], "nite")
    assert (second["rows_read"], second["rows_loaded"], second["rows_duplicate"]) == (6, 0, 6)


def test_nite_bytes_that_are_not_cp932_are_refused(tmp_path, db):
    path = write_nite(tmp_path / "nite.csv")
    path.write_bytes(path.read_bytes() + b"\x82\xff,x,x,x,x,x,x\r\n")
    with pytest.raises(UserError, match=r"not valid cp932 .* line 7"):
        ingest_files(db, [path], "nite")
    assert snapshot(db) == {} or query(db, "select count(*) from reports")[0][0] == 0


def test_xlsx_streamed_with_date_cells_and_numbers(tmp_path, db):
    book = openpyxl.Workbook()
    sheet = book.active
    sheet.append(HEADER)
    base = {h: None for h in HEADER}
    for case, date, diag, product, narrative in [
        (190000001, dt.datetime(2019, 3, 1), 59, 464, "CUT HAND ON KNIFE\nSECOND LINE"),
        (190000002, "03/02/2019", 51, 279.0, "BURNED ON STOVE"),
        (None, dt.datetime(2019, 3, 3), 57, 1842, "NO CASE NUMBER"),
    ]:
        values = dict(base, CPSC_Case_Number=case, Treatment_Date=date, Diagnosis=diag, Fire_Involvement=0,
                      Product_1=product, Product_2=0, Product_3=0, Narrative=narrative)
        sheet.append([values[h] for h in HEADER])
    sheet.append([None] * len(HEADER))                              # an empty row is no record
    path = tmp_path / "neiss2019.xlsx"
    book.save(path)
    [batch] = ingest_files(db, [path], "neiss")
    assert (batch["rows_read"], batch["rows_loaded"], batch["rows_rejected"]) == (3, 2, 1) and identity_holds(batch)
    assert query(db, "select report_id, report_date::varchar, line_no from reports order by 1") == [
        ("190000001", "2019-03-01", 2), ("190000002", "2019-03-02", 3)]
    assert query(db, "select product_code from report_products order by report_id") == [(464,), (279,)]
    assert query(db, "select line_no, reason from quarantine") == [(4, "missing report id")]


def test_not_a_workbook_is_refused(tmp_path, db):
    path = tmp_path / "broken.xlsx"
    path.write_bytes(b"this is not a zip file")
    with pytest.raises(UserError, match="not a readable .xlsx workbook"):
        ingest_files(db, [path], "neiss")


def _decoded_row(case, p1, p2="0", diagnosis="LACERATION", fire="NO/?", narrative="CUT FINGER"):
    values = dict.fromkeys(HEADER, "")
    values.update(CPSC_Case_Number=case, Treatment_Date="2020-05-01", Diagnosis=diagnosis, Fire_Involvement=fire,
                  Product_1=p1, Product_2=p2, Product_3="0", Narrative=narrative)
    return [values[h] for h in HEADER]


def write_codes(path):
    path.write_text("Format name,Starting value for format,Ending value for format,Format value label\n"
                    'PROD,             464,             464,"464 - KNIVES, NOT ELSEWHERE CLASSIFIED"\n'
                    "PROD,             279,             279,279 - GAS RANGES OR OVENS\n"
                    'PROD,            1329,            1329,"1329 - SCOOTERS, UNPOWERED"\n'
                    'PROD,            5023,            5023,"5023 - SCOOTERS, UNPOWERED"\n'
                    "DIAG,              59,              59,59 - LACERATION\n", encoding="utf-8")
    return path


def test_decoded_labels_recover_codes(tmp_path, db):
    rows = [_decoded_row("1", "KNIVES, NOT ELSEWHERE CLASSIFIED", "GAS RANGES OR OVENS"),
            _decoded_row("2", "TABLEWARE AND ACCESSORIES", diagnosis="BURNS, THERMAL", fire="FD", narrative="BURN"),
            _decoded_row("3", "SCOOTERS, UNPOWERED", diagnosis="FRACTURE", narrative="FELL OFF SCOOTER")]
    path = write_rows(tmp_path / "decoded.csv", rows)
    [batch] = ingest_files(db, [path], "neiss-decoded", codes=write_codes(tmp_path / "fmt.csv"))
    assert batch["products_without_code"] == 1
    assert query(db, "select report_id, position, product_code, product_name from report_products order by 1, 2") == [
        ("1", 1, 464, "KNIVES, NOT ELSEWHERE CLASSIFIED"), ("1", 2, 279, "GAS RANGES OR OVENS"),
        ("2", 1, None, "TABLEWARE AND ACCESSORIES"), ("3", 1, 1329, "SCOOTERS, UNPOWERED")]
    assert sorted(query(db, "select report_id, accident_type from report_types")) == [
        ("1", "cut"), ("2", "fire"), ("3", "fall")]


def test_yearly_codes_get_labels_from_the_code_table(tmp_path, db):
    from tests.warehouse_helpers import neiss_row

    path = write_rows(tmp_path / "y.csv", [neiss_row("1", products=("464", "9999", "0"))])
    ingest_files(db, [path], "neiss", codes=write_codes(tmp_path / "fmt.csv"))
    assert query(db, "select product_code, product_name from report_products order by position") == [
        (464, "KNIVES, NOT ELSEWHERE CLASSIFIED"), (9999, None)]


def test_bad_code_table_is_refused(tmp_path, db):
    bad = tmp_path / "codes.csv"
    bad.write_text("a,b\n1,2\n", encoding="utf-8")
    path = write_rows(tmp_path / "decoded.csv", [_decoded_row("1", "KNIVES, NOT ELSEWHERE CLASSIFIED")])
    with pytest.raises(UserError, match="lacks the column"):
        ingest_files(db, [path], "neiss-decoded", codes=bad)
    bad.write_bytes(b"\x00\xff\xfe\x00 not a table \x00")
    with pytest.raises(UserError, match=f"Code table {bad}"):
        ingest_files(db, [path], "neiss-decoded", codes=bad)


def test_user_profile_for_an_unverified_header(tmp_path, db):
    """docs/warehouse.md: a jikojoho export whose header differs, mapped with --profile my.toml."""
    profile = tmp_path / "my_jikojoho.toml"
    profile.write_text('''
name = "my-jikojoho"
source = "jikojoho"
encoding = "cp932"
delimiter = ","
types = ["cut", "fire", "fall"]
[columns]
id = "事故番号"
date = "発生日"
product = "商品名称"
account = "事故の内容"
[report]
id = "id"
date = "date"
date_formats = ["%Y/%m/%d"]
text = ["account"]
[products]
names = ["product"]
[[rules]]
type = "fire"
columns = ["account"]
keywords = ["発火", "火災"]
''', encoding="utf-8")
    path = tmp_path / "export.csv"
    path.write_text("事故番号,発生日,商品名称,事故の内容\nA-1,2023/04/01,モバイルバッテリー,充電中に発火した\n"
                    "A-2,2023/13/01,ヘアドライヤー,煙が出た\n", encoding="cp932")
    with pytest.raises(UserError, match="lacks the column"):
        ingest_files(db, [path], "jikojoho")   # the shipped guess does not fit this export
    [batch] = ingest_files(db, [path], profile)
    assert (batch["rows_loaded"], batch["rows_rejected"], batch["source"]) == (1, 1, "jikojoho")
    assert query(db, "select report_id, accident_type from report_types") == [("A-1", "fire")]
