"""Find (domain, problem) pairs of the blocksworld and hanoi families in a PDDL corpus.

Pairing is by the ``(:domain NAME)`` a problem names. One folder may hold two
domains of the same name (tmkit's 4-operator blocks and its task-motion
variant); then the first one (by file name) that parses together with the
problem wins, which is exactly the one whose predicates and types it uses.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

_DOMAIN_RE = re.compile(r"\(\s*define\s*\(\s*domain\s+([^\s()]+)", re.IGNORECASE)
_PROBLEM_RE = re.compile(r"\(\s*define\s*\(\s*problem\s+([^\s()]+)", re.IGNORECASE)
_USES_RE = re.compile(r"\(\s*:domain\s+([^\s()]+)", re.IGNORECASE)

FAMILIES = ("block", "hanoi")


def default_corpus() -> Path:
    """``../shared/corpus/pddl`` beside the repository root."""
    return Path(__file__).resolve().parents[2] / ".." / "shared" / "corpus" / "pddl"


@dataclass(frozen=True)
class CorpusProblem:
    name: str  # folder/file stem, e.g. "hanoi/pfile6"
    domain: Path
    problem: Path
    candidates: tuple[Path, ...] = ()  # other domains of the same name


def _natural(p: Path) -> tuple:
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", p.as_posix()))


def find_problems(root: Path | None = None, families: tuple[str, ...] = FAMILIES
                  ) -> list[CorpusProblem]:
    """Every problem of a domain whose name contains one of ``families``, sorted."""
    root = Path(root) if root is not None else default_corpus()
    if not root.is_dir():
        return []
    out: list[CorpusProblem] = []
    for folder in sorted({p.parent for p in root.rglob("*.pddl")}, key=_natural):
        domains: dict[str, list[Path]] = {}
        problems: list[tuple[Path, str]] = []
        for f in sorted(folder.glob("*.pddl"), key=_natural):
            text = f.read_text(errors="replace")
            if m := _DOMAIN_RE.search(text):
                domains.setdefault(m.group(1).lower(), []).append(f)
            elif _PROBLEM_RE.search(text) and (u := _USES_RE.search(text)):
                problems.append((f, u.group(1).lower()))
        for f, dname in problems:
            ds = domains.get(dname)
            if not ds or not any(fam in dname for fam in families):
                continue
            name = f"{folder.relative_to(root).as_posix()}/{f.stem}"
            out.append(CorpusProblem(name, ds[0], f, tuple(ds[1:])))
    return out


def load_corpus_task(cp: CorpusProblem):  # -> hybrid.symbolic.Task
    """Load a corpus problem, trying same-named domains in turn (see module doc)."""
    from hybrid.errors import InputError
    from hybrid.symbolic import load_task

    last: Exception | None = None
    for d in (cp.domain, *cp.candidates):
        try:
            return load_task(d, cp.problem), d
        except InputError as e:
            last = e
    assert last is not None
    raise last
