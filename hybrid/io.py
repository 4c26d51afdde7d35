"""File output that never leaves a half-written file behind.

A user's existing report is replaced only by a complete new one: we write to a
temporary file in the same directory and rename it over the target (atomic on
POSIX), so an interrupted run leaves either the old file or the new one.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from hybrid.errors import InputError

#: objects a PDDL problem may declare before anything parses it (``--max-objects`` or
#: the ``HYBRID_MAX_OBJECTS`` environment variable raise it). Why a cap: the PDDL
#: reader and the grounder are superlinear in the objects (a 36 KB problem with 5000
#: objects took over 300 s and 11 GB in ``hybrid check``); the bundled instances have
#: at most a few hundred, and a reachable tower at most about 60.
MAX_OBJECTS = 1000
MAX_OBJECTS_ENV = "HYBRID_MAX_OBJECTS"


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
    if str(path).endswith(("/", os.sep)):  # Path() would drop the slash: a file "newdir"
        raise InputError(f"{what} ends with '/' (a directory); expected a file name", file=path)
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise InputError(f"{what} path is a directory, expected a file (end it with '/' "
                         "where a directory is accepted)", file=p)
    if p.exists() and not p.is_file():
        # outputs are written to a temporary file renamed over the path: a device or a
        # FIFO would be replaced by a regular file (as root, /dev/full or /dev/null)
        raise InputError(f"{what} exists and is not a regular file (a device, FIFO or socket); "
                         "expected a file path", file=p)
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


def temp_beside(path: str | Path) -> tuple[int, Path]:
    """An open temporary file (fd, path) in the directory of ``path``, named
    ``.NAME.PID.XXXX.tmp``: the same file system (so the final rename is atomic),
    hidden, and with the writer's pid, so a later run can tell a leftover of a
    killed process (:func:`remove_stale_temps`) from one still being written."""
    p = Path(path)
    fd, tmp = tempfile.mkstemp(dir=p.parent if str(p.parent) else ".",
                               prefix=f".{p.name}.{os.getpid()}.", suffix=".tmp")
    return fd, Path(tmp)


def commit_temp(tmp: str | Path, path: str | Path) -> Path:
    """Give ``tmp`` the usual permissions (mkstemp makes 0600 files) and rename it
    over ``path``: the old file stays whole until the new one is complete."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)
    return Path(path)


def remove_stale_temps(path: str | Path) -> list[Path]:
    """Remove the temporary files of ``path`` (see :func:`temp_beside`) whose writer
    is dead (a kill -9 gives it no chance to clean up); returns what was removed."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    prefix = f".{p.name}."
    removed: list[Path] = []
    try:
        entries = list(parent.iterdir())
    except OSError:
        return removed
    for e in entries:
        name = e.name
        if not (name.startswith(prefix) and name.endswith(".tmp")):
            continue
        pid_text = name[len(prefix):].split(".", 1)[0]
        if not pid_text.isdigit() or int(pid_text) == os.getpid() or _alive(int(pid_text)):
            continue
        try:
            e.unlink()
            removed.append(e)
        except OSError:
            pass
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    p = Path(path)
    fd, tmp = temp_beside(p)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        commit_temp(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return p


def output_path(path: str | Path, default_name: str) -> Path:
    """An output option's file: a value ending in ``/`` names a directory (created
    if needed) that gets ``default_name``; anything else is the file itself."""
    text = str(path)
    if text.endswith(("/", os.sep)):
        return Path(text) / default_name
    return Path(text)


def _identities(p: Path) -> list[tuple[Any, ...]]:
    """What makes two paths the same file: the resolved path and, for a file that
    exists, its inode (a hard link resolves elsewhere)."""
    keys: list[tuple[Any, ...]] = [("path", str(p.resolve(strict=False)))]
    try:
        st = p.stat()
        keys.append(("inode", st.st_dev, st.st_ino))
    except OSError:
        pass
    return keys


def check_outputs(outputs: Mapping[str, str | Path | None], inputs: Mapping[str, str | Path | None],
                  defaults: Mapping[str, str] | None = None) -> dict[str, Path]:
    """Check every output up front (before loading or planning), so nothing the user
    gave is overwritten and no computed result is lost to a clash found late:

    - each output is writable (:func:`check_writable`), a trailing ``/`` meaning a
      directory (:func:`output_path`, with ``defaults[option]`` as the file name;
      refused for an option without a default name);
    - no two outputs are the same file, and no output is an input (resolved paths,
      and the same inode for hard links): ``--json X --rerun X`` used to keep only
      one, ``--json PROBLEM`` replaced the user's problem with the report;
    - leftovers of killed writers of these outputs are removed.

    ``outputs``/``inputs`` map an option name (``--json``, ``problem``) to a path or
    None (not given). Returns option -> the file to write."""
    defaults = defaults or {}
    files: dict[str, Path] = {}
    for opt, value in outputs.items():
        if value is None or value == "":
            continue
        # (an option without a default file name keeps its '/', which check_writable refuses)
        p = output_path(value, defaults[opt]) if opt in defaults else value
        files[opt] = check_writable(p, opt)
    seen: dict[tuple[Any, ...], str] = {}
    for opt, value in inputs.items():
        if value is not None:
            for key in _identities(Path(value)):
                seen.setdefault(key, opt)
    for opt, p in files.items():
        keys = _identities(p)
        clash = next((seen[k] for k in keys if k in seen), None)
        if clash is not None:
            what = clash if clash.startswith("-") else f"the {clash} file"
            raise InputError(f"{opt} would overwrite {what} ({p}); give a different path",
                             file=p, field=opt)
        for k in keys:
            seen[k] = opt
    for p in files.values():
        remove_stale_temps(p)
    return files


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, default=_default) + "\n")


def to_jsonable(obj: Any) -> Any:
    """Round-trip through json so numpy scalars/arrays become plain Python values."""
    return json.loads(json.dumps(obj, default=_default))


def max_objects(option: int | None = None) -> int:
    """The object cap in force: ``option`` (a CLI ``--max-objects``), else the
    environment variable :data:`MAX_OBJECTS_ENV`, else :data:`MAX_OBJECTS`."""
    if option is not None:
        if option < 1:
            raise InputError(f"--max-objects must be >= 1, got {option}", field="--max-objects")
        return option
    env = os.environ.get(MAX_OBJECTS_ENV)
    if env is None or not env.strip():
        return MAX_OBJECTS
    try:
        value = int(env)
    except ValueError:
        value = 0
    if value < 1:
        raise InputError(f"{MAX_OBJECTS_ENV}={env!r}: expected a whole number >= 1",
                         field=MAX_OBJECTS_ENV)
    return value


def count_pddl_objects(text: str) -> tuple[int, int]:
    """Names declared in a PDDL problem's ``(:objects ...)`` (types after ``-`` not
    counted) and the 1-based line of that section (0 when there is none). A linear
    scan of the text, so it can run before the (superlinear) PDDL reader; comments
    are skipped. A malformed section is counted as far as it goes: the reader
    reports it properly afterwards."""
    code = re.sub(r";[^\n]*", lambda m: " " * len(m.group(0)), text)  # (offsets kept)
    m = re.search(r"\(\s*:objects\b", code, re.IGNORECASE)
    if m is None:
        return 0, 0
    end = code.find(")", m.end())
    body = code[m.end(): end if end >= 0 else len(code)]
    n = 0
    after_dash = False
    for tok in body.split():
        if tok == "-":
            after_dash = True
        elif after_dash:
            after_dash = False
        else:
            n += 1
    return n, text.count("\n", 0, m.start()) + 1


def check_problem_size(problem: str | Path, cap: int | None = None) -> None:
    """Refuse a problem declaring more objects than the cap, before it is parsed,
    with a message naming the cap and how to raise it. A file that cannot be read
    is left to the reader (its message is the precise one)."""
    limit = max_objects(cap)
    p = Path(problem)
    try:
        # only regular files of a size the reader accepts (it refuses the rest itself)
        if not p.is_file() or p.stat().st_size > 16 * 2**20:
            return
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return
    n, line = count_pddl_objects(text)
    if n > limit:
        raise InputError(
            f"the problem declares {n} objects; more than {limit} are refused before parsing "
            f"(reading and grounding grow faster than the object count). Raise the cap with "
            f"--max-objects N or {MAX_OBJECTS_ENV}=N", file=problem, line=line or None)
