"""Shared paths and helpers for the symbolic-layer tests (a module of its own name, not a
conftest: ``from conftest import`` found another directory's conftest in partial runs)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PDDL = REPO / "pddl"
CORPUS = (REPO / ".." / "shared" / "corpus" / "pddl").resolve()
ADL_CORPUS = (REPO / ".." / "shared" / "corpus" / "pddl-adl").resolve()


def corpus_pairs(root: Path = CORPUS) -> list[tuple[Path, Path]]:
    """(domain, problem) for every problem file in the corpus (or another folder).

    A folder may hold several domains (tmkit): a problem goes with the domain of
    the same name that shares the longest file-name prefix with it."""
    if not root.is_dir():
        return []
    pairs = []
    for d in sorted(p for p in root.rglob("*") if p.is_dir()):
        files = sorted(d.glob("*.pddl"))
        doms, probs = [], []
        for f in files:
            head = f.read_text(errors="replace")
            m = re.search(r"\(\s*define\s*\(\s*(domain|problem)\s+([^\s()]+)", head, re.IGNORECASE)
            if not m:
                continue
            if m.group(1).lower() == "domain":
                doms.append((f, m.group(2).lower()))
            else:
                dn = re.search(r"\(\s*:domain\s+([^\s()]+)", head, re.IGNORECASE)
                probs.append((f, dn.group(1).lower() if dn else ""))
        for p, dname in probs:
            cands = [f for f, n in doms if n == dname] or [f for f, _ in doms]
            if not cands:
                continue

            pairs.append((max(cands, key=lambda f, p=p: _shared_prefix(f.stem, p.stem)), p))
    return pairs


def _shared_prefix(a: str, b: str) -> int:
    return next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))


def run_check(*args: str | Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hybrid", "check", *map(str, args)],
                          check=False, capture_output=True, text=True, cwd=REPO, timeout=120)


needs_corpus = pytest.mark.skipif(not CORPUS.is_dir(), reason="../shared/corpus/pddl absent")
