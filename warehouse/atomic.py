"""Replacing a folder in one step: ``exchange`` swaps two paths atomically (Linux ``renameat2``
with ``RENAME_EXCHANGE``), so a reader sees the old folder or the new one, never neither."""
from __future__ import annotations

import ctypes
import os
import shutil
from pathlib import Path

from warehouse import faults

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _renameat2():
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


_EXCHANGE = _renameat2()


def exchange(a: str | Path, b: str | Path) -> bool:
    """Swap the paths ``a`` and ``b`` in one atomic step; False where the system cannot (then nothing moved)."""
    if _EXCHANGE is None:
        return False
    if _EXCHANGE(_AT_FDCWD, os.fsencode(str(a)), _AT_FDCWD, os.fsencode(str(b)), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (22, 38, 95):           # EINVAL, ENOSYS, EOPNOTSUPP: this file system cannot swap
        return False
    raise OSError(err, os.strerror(err), str(a))


def replace_folder(staging: Path, target: Path) -> None:
    """Put ``staging`` at ``target`` (a folder, replaced whole if present) and remove the old one.

    With :func:`exchange` there is no moment without ``target``. Otherwise two renames, through
    ``.<name>.old``; a process killed between them leaves that folder, which the next call puts back
    first (:func:`restore_folder`)."""
    restore_folder(target)
    faults.reached("report:swap")
    if target.exists() and exchange(staging, target):
        shutil.rmtree(staging, ignore_errors=True)          # staging now holds the old folder
        return
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(target, old)
        faults.reached("report:renamed")
    os.replace(staging, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def restore_folder(target: Path) -> None:
    """Put back ``.<name>.old`` when a replacement was killed between its two renames."""
    old = target.with_name(f".{target.name}.old")
    if old.is_dir() and not target.exists():
        os.replace(old, target)
