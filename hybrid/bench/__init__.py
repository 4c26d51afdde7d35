"""Benchmarks that print tables: `hybrid bench NAME [--json FILE]`.

Each module in this package is one benchmark and defines:

- ``DESCRIPTION: str``
- ``add_arguments(parser)`` to add its own options,
- ``run(args) -> list[dict]`` returning one row per measurement,
- optionally ``COLUMNS: list[str]`` (default: the keys of the first row).

Modules are discovered by name, so adding a benchmark touches no shared file.
Benchmarks measure; tests assert behaviour — never the other way round.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
from collections.abc import Iterable
from types import ModuleType
from typing import Any


def parse_args(module: ModuleType, argv: list[str] | None = None, **overrides: Any) -> argparse.Namespace:
    """A benchmark's options as ``hybrid bench NAME`` would parse ``argv``, then
    ``overrides`` set as attributes: how to call ``module.run`` from Python."""
    parser = argparse.ArgumentParser(prog=f"hybrid bench {module.__name__.rsplit('.', 1)[-1]}")
    module.add_arguments(parser)
    ns = parser.parse_args(argv or [])
    for key, value in overrides.items():
        setattr(ns, key, value)
    return ns


def available() -> list[str]:
    import hybrid.bench as pkg

    return sorted(m.name for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_"))


def load(name: str) -> ModuleType:
    from hybrid.errors import PluginError

    mod_name = name.replace("-", "_")
    if mod_name not in available():
        raise PluginError(f"unknown benchmark '{name}'; available: {', '.join(available())}")
    return importlib.import_module(f"hybrid.bench.{mod_name}")


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        if v == 0.0:
            return "0"
        a = abs(v)
        if a >= 1e4 or a < 1e-3:
            return f"{v:.2e}"
        return f"{v:.4g}"
    if v is None:
        return "-"
    return str(v)


def format_table(rows: list[dict], columns: Iterable[str] | None = None) -> str:
    """A plain-text table (pipe- and log-friendly, no terminal needed)."""
    if not rows:
        return "(no rows)"
    cols = list(columns) if columns else list(rows[0].keys())
    cells = [[_fmt(r.get(c)) for c in cols] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    line = "  ".join(c.rjust(w) for c, w in zip(cols, widths))
    sep = "  ".join("-" * w for w in widths)
    body = ["  ".join(v.rjust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join([line, sep, *body])
