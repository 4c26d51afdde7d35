"""Search over action sequences (skeletons), informed by level 1 (paper, section 4.3).

Strategies are plugins (:mod:`hybrid.plugins`, entry-point group ``hybrid.search``):
``mcts``, ``best-first``, ``beam``, ``mcts-parallel`` and ``fast-downward`` are built in; :func:`get_strategy` /
:func:`make_strategy` find any installed one by name. All of them share
:class:`SearchNode`, read a :class:`SearchProblem` (task + backend + limits +
observers) and return a :class:`SearchResult` with the best skeleton and the
ranked top-k candidates for levels 2 and 3. Searches emit events
(:mod:`hybrid.search.events`) and never print.

Example::

    from hybrid.search import Limits, SearchProblem, make_strategy
    result = make_strategy("mcts", ["rollouts=200", "c=1.0"]).search(
        SearchProblem(task, backend, Limits(seed=0, time_limit=10)))
    print(result.plan(task), result.best_score, result.stop_reason)
"""

from hybrid.plugins import describe_options, parse_options
from hybrid.plugins import strategies as default_registry
from hybrid.search.core import (
                                Candidate,
                                Limits,
                                SearchContext,
                                SearchNode,
                                SearchProblem,
                                SearchResult,
                                SymbolicTask,
)
from hybrid.search.events import Expanded, Finished, NewBest, Observer, Pruned, Scored, SearchEvent
from hybrid.search.strategy import Strategy, available_strategies, get_strategy, make_strategy

__all__ = [
                                "Candidate",
                                "Expanded",
                                "Finished",
                                "Limits",
                                "NewBest",
                                "Observer",
                                "Pruned",
                                "Scored",
                                "SearchContext",
                                "SearchEvent",
                                "SearchNode",
                                "SearchProblem",
                                "SearchResult",
                                "Strategy",
                                "SymbolicTask",
                                "available_strategies",
                                "default_registry",
                                "describe_options",
                                "get_strategy",
                                "make_strategy",
                                "parse_options",
]
