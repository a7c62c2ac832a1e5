"""Text from data that reaches a terminal: which characters could control it, and how to show them.

C0 and C1 controls, DEL, and the bidirectional overrides, embeddings, isolates and marks can
clear, move or reorder what a terminal shows; a name must not carry them.
"""
from __future__ import annotations

import re

UNSAFE = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u2028\u2029\u202a-\u202e\u2066-\u2069]")
UNSAFE_IN_NAMES = re.compile("[\t\n" + UNSAFE.pattern[1:])      # a name may not even hold a tab or a newline


def unsafe_character(text: str) -> str | None:
    """The first character of ``text`` not allowed in a name, as ``U+009B``; None if there is none."""
    match = UNSAFE_IN_NAMES.search(text)
    return f"U+{ord(match.group()):04X}" if match else None


def printable(text: str) -> str:
    """``text`` with each terminal-controlling character shown as its escape (``\\x9b``, ``\\u202e``);
    tabs and newlines are kept (they are the output's own layout)."""
    return UNSAFE.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), text)


def printable_json(text: str) -> str:
    """A JSON document with each terminal-controlling character written as its ``\\uXXXX`` escape
    (the same value to a JSON reader; such characters only occur inside strings)."""
    return UNSAFE.sub(lambda m: f"\\u{ord(m.group()):04x}", text)
