"""Live processes whose command line names a path (what a command left running)."""
from __future__ import annotations

import os
from pathlib import Path


def processes_naming(text) -> list[str]:
    """Command lines of live processes (not this one) that name ``text``."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) != os.getpid():
            try:
                cmd = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if str(text) in cmd:
                found.append(cmd)
    return found
