"""Roles (object | surface): the shipped table, validation, and their place in a version's lineage."""
from __future__ import annotations

import pytest

from priors.build import build_priors
from priors.roles import DEFAULT_PATH, load_roles, manifest_surfaces
from priors.store import PriorStore
from priors.vocabulary import load_vocabulary
from test_priors_store import reports, VOCAB
from priors_fakes import make_warehouse, write_vocabulary
from warehouse.errors import UserError


def test_shipped_roles_name_structure_only():
    roles = load_roles()
    assert {"floor", "wall", "ceiling", "window", "door"} <= roles.surfaces
    for thing in ("rug", "floor mat", "stairs", "cables", "wire", "knife", "stove", "counter"):
        assert roles.role(thing) == "object"
    vocabulary_objects = set(load_vocabulary().objects)
    assert {"floor", "wall", "window", "door"} <= vocabulary_objects      # the ones the priors know


@pytest.mark.parametrize("text, message", [
    ("name,role\nfloor,surface\n", "header 'object,role'"),
    ("object,role\nfloor,structure\n", "role 'structure' is not one of object, surface"),
    ("object,role\nfloor,surface\nfloor,object\n", "line 3 names 'floor' again"),
    ("object,role\n,surface\n", "line 2: the object name is empty"),
    ("object,role\nfloor\n", "line 2: expected 2 fields"),
])
def test_a_bad_roles_file_is_a_user_error(tmp_path, text, message):
    path = tmp_path / "roles.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(UserError, match=message):
        load_roles(path)


def test_roles_join_the_version_lineage(tmp_path):
    db = tmp_path / "warehouse.duckdb"
    make_warehouse(db, reports())
    vocab = write_vocabulary(tmp_path / "vocab.csv", VOCAB)
    priors = tmp_path / "priors"
    first = build_priors(db, priors, vocabulary=vocab)
    assert not build_priors(db, priors, vocabulary=vocab)["published"]       # same roles: same version
    custom = tmp_path / "roles.csv"
    custom.write_text("object,role\nrug,surface\n", encoding="utf-8")
    second = build_priors(db, priors, vocabulary=vocab, roles=custom)
    assert second["published"] and second["version"] != first["version"]
    store = PriorStore(priors)
    manifest = store.manifest(second["version"])
    assert manifest["roles"]["surfaces"] == ["rug"] and manifest["roles"]["sha256"] == load_roles(custom).sha256
    assert (priors / "roles" / f"{manifest['roles']['sha256']}.csv").read_bytes() == custom.read_bytes()
    loaded = store.load(second["version"])
    assert loaded.role("rug") == "surface" and loaded.role("floor") == "object"
    assert store.load(first["version"]).surfaces == load_roles(DEFAULT_PATH).surfaces
    assert store.verify(second["version"])["ok"]
    (priors / "roles" / f"{manifest['roles']['sha256']}.csv").write_text("object,role\n", encoding="utf-8")
    assert any("roles/" in p for p in store.verify(second["version"])["problems"])


def test_a_version_from_before_roles_gets_the_shipped_surfaces():
    assert manifest_surfaces({"version": "v-old"}) == load_roles().surfaces
    assert manifest_surfaces({"roles": {"surfaces": ["wall"]}}) == frozenset({"wall"})
