"""Same seed, same search, whatever PYTHONHASHSEED: no order depends on string hashing."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

SCRIPT = textwrap.dedent('''
    import json
    from hybrid.lgp.backend import EndStateResult
    from hybrid.search import Limits, SearchProblem, make_strategy

    NAMES = ["red", "green", "blue", "cyan", "magenta"]

    class SetTask:
        """States are frozensets of strings; applicable() iterates the set, so its
        order changes with PYTHONHASHSEED -- the search must not care."""
        init = frozenset()
        has_goal = False
        def applicable(self, s):
            if len(s) >= 4:
                return []
            return [NAMES.index(n) for n in set(NAMES) - s]
        def successor(self, s, a):
            return s | {NAMES[a]}
        def is_goal(self, s):
            return True
        def action_name(self, a):
            return "(add " + NAMES[a] + ")"
        def action_cost(self, a):
            return 1.0

    class B:
        name = "fake"
        def end_state(self, sk):
            w = [0.3, -0.2, 0.5, 0.1, -0.4]
            return EndStateResult(feasible=True, cost=0.0,
                                  score=sum(w[a] * (i + 1) for i, a in enumerate(sk)))
        def stats(self):
            return {}

    out = {}
    for name, opts in [("mcts", ["rollouts=80"]), ("best-first", ["max_expansions=20"]),
                       ("beam", ["width=3"])]:
        trace = []
        r = make_strategy(name, opts).search(SearchProblem(
            SetTask(), B(), Limits(seed=5), observers=[lambda e: trace.append(e.as_dict())]))
        out[name] = [list(r.best_skeleton), [list(c.skeleton) for c in r.candidates],
                     [e.get("skeleton") for e in trace if e["kind"] == "scored"]]
    print(json.dumps(out))
''')


def _run(hashseed: str) -> str:
    env = dict(os.environ, PYTHONHASHSEED=hashseed)
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env,
                       cwd=Path(__file__).resolve().parents[2], timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_results_do_not_depend_on_pythonhashseed():
    a, b = _run("1"), _run("12345")
    assert a == b
    assert '"mcts"' in a and len(a) > 200
