"""File output that never leaves a half-written file behind.

A user's existing report is replaced only by a complete new one: we write to a
temporary file in the same directory and rename it over the target (atomic on
POSIX), so an interrupted run leaves either the old file or the new one.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from hybrid.errors import InputError


def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def check_writable(path: str | Path, what: str = "output") -> Path:
    """Fail early (before hours of planning) when an output path cannot be written.

    A missing directory is created (like ``mkdir -p``): asking for ``out/r.json``
    should not fail because ``out/`` is new. Anything else that blocks writing is
    an input error.
    """
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise InputError(f"{what} path is a directory, expected a file", file=p)
    if not parent.exists():
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the directory of {what}: {exc.strerror or exc}", file=p)
    if not parent.is_dir():
        raise InputError(f"{what}: {parent} is not a directory", file=p)
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise InputError(f"{what} is not writable", file=p)
    return p


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    p = Path(path)
    fd, tmp = tempfile.mkstemp(dir=p.parent if str(p.parent) else ".", prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        # mkstemp makes 0600 files; an output should get the usual permissions
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return p


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, default=_default) + "\n")


def to_jsonable(obj: Any) -> Any:
    """Round-trip through json so numpy scalars/arrays become plain Python values."""
    return json.loads(json.dumps(obj, default=_default))
