"""The sweep summary: median and spread of score and time per strategy and size.

Spread is the inter-quartile range (q25..q75), robust to the few runs a noisy
machine makes slow. Score statistics are over rows that finished with a finite
objective; ``feasible`` counts rows whose levels run were all feasible. Time is
``hybrid.plan``'s (search and the levels run), not loading the instance
(``load_s`` in the rows) nor process start-up.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable
from typing import Any

import numpy as np

COLUMNS = ["strategy", "size", "runs", "failed", "feasible", "score_med", "score_q25",
           "score_q75", "time_med", "time_q25", "time_q75"]


def size_bucket(objects: int | None, width: int) -> str:
    """``10-14`` style buckets of ``width`` sizes (aligned to multiples of width)."""
    if objects is None:
        return "-"
    if width <= 1:
        return str(objects)
    lo = (objects // width) * width
    return f"{lo}-{lo + width - 1}"


def _q(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def summarize(rows: Iterable[dict[str, Any]], bucket: int = 5) -> list[dict[str, Any]]:
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(str(r.get("strategy")), size_bucket(r.get("objects"), bucket))].append(r)

    def order(k: tuple[str, str]) -> tuple[str, int, str]:
        head = k[1].split("-")[0]
        return (k[0], int(head) if head.isdigit() else 10**9, k[1])

    out = []
    for key in sorted(groups, key=order):
        rs = groups[key]
        ok = [r for r in rs if r.get("status") == "ok"]
        scores = [float(r["objective"]) for r in ok
                  if r.get("objective") is not None and math.isfinite(float(r["objective"]))]
        times = [float(r["time_s"]) for r in ok if r.get("time_s") is not None]
        out.append({"strategy": key[0], "size": key[1], "runs": len(rs),
                    "failed": len(rs) - len(ok), "feasible": sum(bool(r.get("feasible")) for r in ok),
                    "score_med": _q(scores, 50), "score_q25": _q(scores, 25),
                    "score_q75": _q(scores, 75), "time_med": _q(times, 50),
                    "time_q25": _q(times, 25), "time_q75": _q(times, 75)})
    return out
