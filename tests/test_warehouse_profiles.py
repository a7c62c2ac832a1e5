"""Profiles: the shipped ones load; unknown names and bad files are one-sentence UserErrors."""
from __future__ import annotations

import pytest

from warehouse.errors import UserError
from warehouse.profiles import load_profile, shipped_profiles


def test_shipped_profiles_load():
    assert {"neiss", "neiss-decoded", "nite", "jikojoho"} <= set(shipped_profiles())
    for name in shipped_profiles():
        profile = load_profile(name)
        assert profile.rules and set(r.type for r in profile.rules) <= set(profile.types)
    neiss = load_profile("neiss")
    assert neiss.source == "neiss" and neiss.product_codes == ("product_1", "product_2", "product_3")
    assert load_profile("nite").encoding == "cp932" and load_profile("nite").id_column in load_profile("nite").optional


def test_dialect_auto(tmp_path):
    neiss = load_profile("neiss")
    assert neiss.dialect(tmp_path / "neiss2020.tsv") == ("\t", "")
    assert neiss.dialect(tmp_path / "neiss2020.csv") == (",", '"')


@pytest.mark.parametrize("text, needle", [
    ("source = ", "not valid TOML"),
    ('name = "x"\n', "'source' is missing"),
    ('source = "s"\n', "needs 'codes' and/or 'names'"),
    ('source = "s"\n[products]\nnames = ["p"]\n[[rules]]\ntype = "burn"\ncolumns = ["p"]\nin = ["1"]\n', "not in types"),
    ('source = "s"\n[products]\nnames = ["p"]\n[[rules]]\ntype = "cut"\ncolumns = ["p"]\npattern = "("\n', "bad regular expression"),
    ('source = "s"\n[products]\nnames = ["p"]\n[[rules]]\ntype = "cut"\ncolumns = ["p"]\n', "needs exactly one of"),
    ('source = "s"\nencoding = "klingon"\n[products]\nnames = ["p"]\n', "unknown encoding"),
])
def test_bad_profile_files(tmp_path, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(UserError, match=needle):
        load_profile(path)


def test_unknown_name_and_missing_file(tmp_path):
    with pytest.raises(UserError, match="Unknown profile 'nope'.*neiss-decoded"):
        load_profile("nope")
    with pytest.raises(UserError, match="does not exist"):
        load_profile(tmp_path / "missing.toml")
