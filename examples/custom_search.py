"""A custom search strategy plugin: greedy hill-climbing on the level-1 score.

A strategy is a class with ``name``, an ``Options`` dataclass (its fields are
what ``--search-opt key=value`` may set, typed) and ``search(problem) ->
SearchResult``. ``SearchContext`` does the bookkeeping every strategy shares
(budgets, RNG, counters, ranked candidates, events), so the strategy itself is
only its idea. Register it explicitly, as below, or from your own package::

    [project.entry-points."hybrid.search"]
    greedy = "mypkg.search:Greedy"

    python examples/custom_search.py
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import hybrid
from hybrid.search import SearchContext, SearchProblem, SearchResult, Strategy, default_registry
from hybrid.search.core import STOP_EXHAUSTED, feasible_score, new_children

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class GreedyOptions:
    patience: int = field(default=1, metadata={"help": "steps allowed without improvement"})


class Greedy(Strategy):
    """Follow the child with the best level-1 score until nothing improves."""

    name = "greedy"
    Options = GreedyOptions

    def search(self, problem: SearchProblem) -> SearchResult:
        ctx = SearchContext(problem, self.name)
        node, best, stale = ctx.root(), float("-inf"), 0
        seen = {node.state}
        while (reason := ctx.budget_reason()) is None:
            ctx.iterations += 1
            ctx.expanded += 1
            scored = [(feasible_score(ctx.evaluate_node(c)), i, c)
                      for i, c in enumerate(new_children(ctx, node, seen, macro=True))]
            scored = [(s, i, c) for s, i, c in scored if s is not None]
            if not scored:
                reason = STOP_EXHAUSTED
                break
            s, _, node = max(scored, key=lambda e: (e[0], -e[1]))
            stale = 0 if s > best else stale + 1
            best = max(best, s)
            if stale > self.options.patience:
                reason = STOP_EXHAUSTED
                break
        return ctx.result(reason, self.options_dict())


def main() -> hybrid.Solution:
    default_registry().register("greedy", Greedy, replace=True)
    problem = hybrid.load(ROOT / "pddl/tower/domain.pddl", ROOT / "pddl/tower/tower-6-s0.pddl",
                          scene=ROOT / "geometry/tower-6-s0.yaml")
    solution = hybrid.plan(problem, search="greedy", search_options=["patience=1"], levels="end")
    print(solution.plan)
    print(f"objective {solution.objective:.3f} after {solution.search['evaluated']} end states")
    return solution


if __name__ == "__main__":
    main()
