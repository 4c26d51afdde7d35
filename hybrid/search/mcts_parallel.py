"""``mcts-parallel``: root-parallel MCTS with a shared level-1 cache.

``workers`` independent MCTS trees (the ``mcts`` strategy's own loop), one
per worker process, each with a seed derived from the run's seed
(``numpy.random.SeedSequence(seed).spawn(workers)``; with one worker the seed
itself, so ``workers=1 rounds=1`` *is* ``mcts``). The rollout budget is split
between the trees. They run in ``rounds``: after each round every tree reports
the level-1 results it computed (keyed, like the default backend's cache, by
the end state's kinematic structure) and its top candidates; the driver merges
them in tree order and hands each tree the others' results, so a structure
solved by one tree is a cache hit for all of them from the next round on.
The answer is the best of the merged candidates (ties: shorter skeleton, lower
tree index, earlier found).

Why this is deterministic for a given seed, ``workers`` and ``rounds`` (under
rollout budgets; a time limit is never deterministic): trees exchange
information only at round boundaries, and the merge order is fixed, so process
scheduling cannot change what any tree sees. ``processes=false`` runs the same
trees round-robin in this process and gives the same result (the tests check
that), which is also the fallback when the backend cannot be pickled (e.g. one
wrapped by a rerun logger).

Why root parallelism and not a shared tree: level-1 solves (milliseconds to a
second each) dominate; independent trees need no locking, scale to any number
of processes, and the shared cache recovers most of what a shared tree would
save. On two cores the speedup is bounded by the process start-up (each worker
imports the planner) and by the trees' overlap -- see ``hybrid bench sweep``.
"""

from __future__ import annotations

import math
import multiprocessing
import pickle
import time
from copy import copy
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from hybrid.errors import InputError
from hybrid.lgp.backend import BackendProxy, EndStateResult
from hybrid.search.core import (
    STOP_EVALUATIONS,
    STOP_EXHAUSTED,
    STOP_ITERATIONS,
    STOP_TIME,
    Candidate,
    Limits,
    SearchContext,
    SearchProblem,
    SearchResult,
)
from hybrid.search.events import Finished, NewBest
from hybrid.search.mcts import MCTSOptions, MCTSRun, resolve_rollouts
from hybrid.search.strategy import Strategy

if TYPE_CHECKING:
    from hybrid.lgp.backend import Backend
    from hybrid.search.core import SymbolicTask

TIME_SHARE = 0.95  # of the search's time limit given to the trees' rounds


@dataclass
class ParallelMCTSOptions(MCTSOptions):
    workers: int = field(default=2, metadata={"help": "independent trees, one per process"})
    rounds: int = field(default=4, metadata={
        "help": "synchronizations: trees exchange level-1 results after each round"})
    processes: bool = field(default=True, metadata={
        "help": "trees in worker processes (false: round-robin here; same result)"})

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.workers < 1:
            raise InputError(f"workers must be >= 1, got {self.workers}", field="workers")
        if self.rounds < 1:
            raise InputError(f"rounds must be >= 1, got {self.rounds}", field="rounds")


def tree_seeds(seed: int, k: int) -> list[int]:
    """Seeds of the k trees: the seed itself for one tree, else SeedSequence children."""
    if k == 1:
        return [int(seed)]
    return [int(c.generate_state(1)[0]) for c in np.random.SeedSequence(int(seed)).spawn(k)]


def split_budget(total: int, k: int) -> list[int]:
    """``total`` rollouts over k trees as evenly as possible (each at least 1)."""
    return [max(1, total // k + (1 if i < total % k else 0)) for i in range(k)]


class CacheView(BackendProxy):
    """A backend proxy with this tree's view of the shared level-1 cache.

    ``known`` holds results merged from other trees (at round boundaries),
    ``new`` this tree's own solves since the last exchange. Keys are the
    backend's ``cache_key(skeleton)``; a backend without one (None) is passed
    through uncached. Entries are ``structure_result``s, without any skeleton's
    action cost: a hit is charged for the skeleton that asked (``charge``), as
    the default backend's own cache does, so skeletons of different lengths
    reaching one structure keep their own scores. A miss is always marked
    ``cached=False`` even if the inner backend had it, so counts do not depend on
    whether trees share one inner backend (in-process) or not (processes).
    """

    def __init__(self, inner: Any) -> None:
        super().__init__(inner)
        self.known: dict[Any, EndStateResult] = {}
        self.new: dict[Any, EndStateResult] = {}

    def end_state(self, skeleton: Any) -> EndStateResult:
        key = self.inner.cache_key(skeleton)
        if key is None:
            return self.inner.end_state(skeleton)
        hit = self.new.get(key)
        if hit is None:
            hit = self.known.get(key)
        if hit is not None:
            return self.inner.charge(replace(hit, cached=True), skeleton)
        res = replace(self.inner.structure_result(skeleton), cached=False)
        self.new[key] = res
        return self.inner.charge(res, skeleton)

    def absorb(self, entries: dict[Any, EndStateResult]) -> None:
        for k, v in entries.items():
            if k not in self.new:
                self.known.setdefault(k, v)

    def take_new(self) -> dict[Any, EndStateResult]:
        out = self.new
        self.known.update(out)
        self.new = {}
        return out


class Tree:
    """One MCTS tree, advanced round by round (lives in a worker or in-process).

    A round ends at a share ``frac`` of each budget the tree has: rollouts,
    evaluations (``SearchContext.max_evaluations``) and a time slice
    (``SearchContext.deadline``); the tree is done after the last round or
    when its space is exhausted.
    """

    def __init__(self, task: SymbolicTask, backend: Backend, stop_at_goal: bool, limits: Limits,
                 opts: MCTSOptions) -> None:
        self.view = CacheView(backend)
        sp = SearchProblem(task=task, backend=self.view, limits=limits,
                           stop_at_goal=stop_at_goal)
        self.opts = copy(opts)
        self.final: int | None = resolve_rollouts(self.opts.rollouts, limits)
        self.ctx = SearchContext(sp, "mcts", self.opts.max_depth)
        self.max_ev = None if math.isinf(self.ctx.max_evaluations) else int(self.ctx.max_evaluations)
        self.run = MCTSRun(self.ctx, self.opts)
        self.reason: str | None = None

    def step(self, frac: float, slice_s: float | None,
             incoming: dict[Any, EndStateResult]) -> dict[str, Any]:
        self.view.absorb(incoming)
        c = self.ctx
        if self.reason is None:
            last = frac >= 1.0
            if self.final is not None:
                self.opts.rollouts = self.final if last else math.ceil(self.final * frac)
            if self.max_ev is not None:
                c.max_evaluations = self.max_ev if last else math.ceil(self.max_ev * frac)
            if slice_s is not None:
                c.deadline = time.perf_counter() + slice_s
            reason = self.run.loop()
            if last or reason == STOP_EXHAUSTED:
                self.reason = reason
        return {"new": self.view.take_new(), "candidates": c.topk.ranked(), "reason": self.reason,
                "counts": (c.expanded, c.evaluated, c.cache_hits, c.generated, c.iterations)}


def _rank(c: Candidate, tree: int) -> tuple[float, int, int, int]:
    return (-c.score, len(c.skeleton), tree, c.found_at)


def merge_candidates(per_tree: list[list[Candidate]], k: int) -> list[Candidate]:
    """The k best, one per end state, ranked by (-score, length, tree, found_at)."""
    best: dict[Any, tuple[tuple, Candidate]] = {}
    for t, cands in enumerate(per_tree):
        for c in cands:
            r = _rank(c, t)
            old = best.get(c.state)
            if old is None or r < old[0]:
                best[c.state] = (r, c)
    return [c for _, c in sorted(best.values(), key=lambda e: e[0])][:k]


def _stop_reason(reasons: list[str | None]) -> str:
    for r in (STOP_EXHAUSTED, STOP_TIME, STOP_EVALUATIONS):
        if r in reasons:
            return r
    return STOP_ITERATIONS


class ParallelMCTS(Strategy[ParallelMCTSOptions]):
    name = "mcts-parallel"
    Options = ParallelMCTSOptions

    def __init__(self, options: Any = None) -> None:
        super().__init__(options)
        self.last_cache: dict[Any, EndStateResult] = {}
        self.mode = ""

    def search(self, problem: SearchProblem) -> SearchResult:
        o = self.options
        t0 = time.perf_counter()
        k = o.workers
        lim = problem.limits
        rollouts = resolve_rollouts(o.rollouts, lim)
        if rollouts is None and lim.time_limit is None and lim.max_evaluations is None:
            raise InputError("mcts-parallel with rollouts=none needs a time limit or "
                             "max_evaluations", field="rollouts")
        # rounds end a little early: merging, pipes and worker exit need their moment
        deadline = math.inf if lim.time_limit is None else t0 + TIME_SHARE * lim.time_limit
        base = MCTSOptions(**{f: getattr(o, f) for f in MCTSOptions.__dataclass_fields__})
        budgets: list[int | None] = (
            [None] * k if rollouts is None else list(split_budget(rollouts, k)))
        per_tree_opts = [replace(base, rollouts=b) for b in budgets]
        max_ev = None if lim.max_evaluations is None else max(1, -(-lim.max_evaluations // k))
        limits = [replace(lim, seed=s, max_evaluations=max_ev) for s in tree_seeds(lim.seed, k)]
        stop_at_goal = problem.goal_terminal
        trees: list[Any] = []
        remote = False
        if o.processes and k > 1:
            try:
                blobs = [pickle.dumps((problem.task, problem.backend, stop_at_goal, limits[i],
                                       per_tree_opts[i])) for i in range(k)]
                remote = True
            except Exception:  # noqa: BLE001 -- an unpicklable backend (e.g. a logger proxy): run here
                remote = False
        self.mode = "processes" if remote else "in-process"
        try:
            if remote:
                from hybrid.scale.parallel import RemoteTree  # the process machinery

                mpctx = multiprocessing.get_context("spawn")
                trees = [RemoteTree(mpctx, blob) for blob in blobs]
                for t in trees:
                    t.ready()
            else:
                if lim.time_limit is not None and k > 1:
                    limits = [replace(li, time_limit=lim.time_limit / k) for li in limits]
                trees = [Tree(problem.task, problem.backend, stop_at_goal, limits[i],
                              per_tree_opts[i]) for i in range(k)]
            return self._rounds(problem, trees, remote, deadline, t0)
        finally:
            if remote:
                for t in trees:
                    t.close()
                for t in trees:
                    t.reap()

    def _rounds(self, problem: SearchProblem, trees: list[Any], remote: bool,
                deadline: float, t0: float) -> SearchResult:
        o = self.options
        k = len(trees)
        merged: dict[Any, EndStateResult] = {}
        outgoing: dict[Any, EndStateResult] = {}
        reports: list[dict[str, Any]] = [{} for _ in range(k)]
        best_score: float | None = None
        observers = tuple(problem.observers)
        for j in range(o.rounds):
            frac = (j + 1) / o.rounds
            slice_s = None
            if math.isfinite(deadline):  # the time left, shared by the rounds left
                slice_s = max(0.0, deadline - time.perf_counter()) / (o.rounds - j)
                if not remote:
                    slice_s /= k  # in-process trees take turns
            if remote:
                for t in trees:
                    t.send_step(frac, slice_s, outgoing)
                reports = [t._reply() for t in trees]
            else:
                reports = [t.step(frac, slice_s, outgoing) for t in trees]
            outgoing = {}
            for rep in reports:  # tree order: deterministic
                for key, res in rep["new"].items():
                    if key not in merged:
                        merged[key] = res
                        outgoing[key] = res
            cands = merge_candidates([r["candidates"] for r in reports], problem.limits.top_k)
            if cands and (best_score is None or cands[0].score > best_score):
                best_score = cands[0].score
                for ob in observers:
                    ob(NewBest(cands[0].skeleton, best_score, sum(r["counts"][1] for r in reports)))
            if all(r["reason"] is not None for r in reports) or time.perf_counter() >= deadline:
                break
        self.last_cache = merged
        counts = np.sum([r["counts"] for r in reports], axis=0).tolist()
        cands = merge_candidates([r["candidates"] for r in reports], problem.limits.top_k)
        reasons = [r["reason"] for r in reports]
        if time.perf_counter() >= deadline and any(r is None for r in reasons):
            reasons.append(STOP_TIME)
        best = cands[0] if cands else None
        res = SearchResult(strategy=self.name, best_skeleton=None if best is None else best.skeleton,
                           best=None if best is None else best.end, candidates=cands,
                           expanded=int(counts[0]), evaluated=int(counts[1]),
                           cache_hits=int(counts[2]), generated=int(counts[3]),
                           iterations=int(counts[4]), time_s=time.perf_counter() - t0,
                           stop_reason=_stop_reason(reasons), options=self.options_dict())
        for ob in observers:
            ob(Finished(self.name, res.stop_reason, res.expanded, res.evaluated, res.best_score,
                        res.time_s))
        return res
