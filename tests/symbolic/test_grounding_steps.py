"""The grounder's output, pinned: every bundled problem and a sample of the shared
corpus ground to the same actions with the same preconditions and effects as when
``ground`` was split into named steps (a fingerprint of names and atom sets, so a
renumbering passes and a changed action does not). Regenerate the fingerprints only
for an intended change: ``python tests/symbolic/test_grounding_steps.py``."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
DATA = Path(__file__).parent / "data" / "grounding_fingerprints.json"
CORPUS = REPO.parent / "shared" / "corpus" / "pddl"
CASES = [
    ("pddl/tower/domain.pddl", "pddl/tower/tower-6-s0.pddl"),
    ("pddl/tower/domain.pddl", "pddl/tower/tower-3.pddl"),
    ("pddl/cup/domain.pddl", "pddl/cup/cup-3.pddl"),
    ("pddl/blocksworld/domain.pddl", "pddl/blocksworld/blocks-4.pddl"),
    ("corpus:classical-domains/hanoi/domain.pddl", "corpus:classical-domains/hanoi/pfile3.pddl"),
    ("corpus:classical-domains/blocks-3op/domain.pddl",
     "corpus:classical-domains/blocks-3op/pfile2.pddl"),
    ("corpus:potassco-ipc2000-blocks-typed/domain.pddl",
     "corpus:potassco-ipc2000-blocks-typed/instance-4.pddl"),
]


def _path(p: str) -> Path:
    return CORPUS / p[len("corpus:"):] if p.startswith("corpus:") else REPO / p


def fingerprint(domain: Path, problem: Path) -> dict[str, object]:
    from hybrid.symbolic import load_task

    task = load_task(domain, problem, warn=False)
    g = task.grounding

    def atom(i: int) -> str:
        args = [g.objects[a] for a in g.atom_args[i] if a >= 0]
        return f"({' '.join([g.preds[g.atom_pred[i]], *args])})"

    F = g.num_atoms
    rows = []
    for a in range(g.num_actions):
        pos = sorted(atom(i) for i in g.pre_pos[a] if i < F)
        neg = sorted(atom(i) for i in g.pre_neg[a] if i < F)
        add = sorted(atom(i) for i in g.add_idx[g.add_ptr[a]:g.add_ptr[a + 1]])
        dele = sorted(atom(i) for i in g.del_idx[g.del_ptr[a]:g.del_ptr[a + 1]])
        rows.append((task.action_name(a), pos, neg, add, dele, float(g.cost[a])))
    goal = (sorted(atom(i) for i in g.goal_pos), sorted(atom(i) for i in g.goal_neg))
    init = sorted(atom(i) for i in np.flatnonzero(g.init))
    blob = json.dumps([sorted(rows), goal, init, g.has_goal, g.goal_false], sort_keys=True)
    return {"actions": g.num_actions, "atoms": F,
            "sha256": hashlib.sha256(blob.encode()).hexdigest()}


@pytest.mark.parametrize("domain, problem", CASES, ids=[Path(p).stem for _, p in CASES])
def test_grounding_is_unchanged(domain, problem):
    d, p = _path(domain), _path(problem)
    if not (d.is_file() and p.is_file()):
        pytest.skip("the shared corpus is not beside this checkout")
    want = json.loads(DATA.read_text())[f"{domain}|{problem}"]
    assert fingerprint(d, p) == want


if __name__ == "__main__":  # regenerate (an intended change to the grounder)
    out = {f"{d}|{p}": fingerprint(_path(d), _path(p)) for d, p in CASES}
    DATA.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    sys.exit(0)
