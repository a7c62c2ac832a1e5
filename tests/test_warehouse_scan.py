"""The record scan's UTF-8 check skips the decoder for ASCII chunks, but not across a split character."""
from __future__ import annotations

import pytest

from warehouse import files
from warehouse.errors import UserError


def _scan(path):
    return files.scan_records(path, '"', lambda offsets, lines: None, check_utf8=True)


@pytest.fixture
def small_chunks(monkeypatch):
    monkeypatch.setattr(files, "CHUNK", 16)


def test_a_character_split_across_chunks_then_ascii_is_valid(tmp_path, small_chunks):
    path = tmp_path / "ok.csv"
    head = b"id,text\n1,abcd"                      # 14 bytes: "\xc3\xa9" spans bytes 15 and 16
    path.write_bytes(head + b"e\xc3\xa9" + b"-only ascii after-\n2,x\n")
    assert len(head + b"e\xc3") == 16
    assert _scan(path) == 2


def test_a_truncated_character_before_an_ascii_chunk_is_refused(tmp_path, small_chunks):
    path = tmp_path / "bad.csv"
    # \xc3 ends chunk 1, chunk 2 is ASCII, and chunk 3 starts with a continuation byte that would
    # complete \xc3 if chunk 2 were not decoded
    path.write_bytes(b"id,text\n1,abcde\xc3" + b"ascii only here!" + b"\xa9\n2,x\n")
    with pytest.raises(UserError, match="not valid utf-8"):
        _scan(path)


def test_a_bad_byte_in_a_later_chunk_is_refused(tmp_path, small_chunks):
    path = tmp_path / "bad2.csv"
    path.write_bytes(b"id,text\n1,abcdefgh" + b"ijklmnop\n2,\xff\xfe\n")
    with pytest.raises(UserError, match="not valid utf-8"):
        _scan(path)
