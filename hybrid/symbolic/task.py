"""The grounded task: a fast STRIPS state space over a PDDL problem.

A state is a Python ``int`` used as a bitset over the fluent atoms: hashable,
immutable, compared and hashed in C, and a successor is two big-int operations
``(s & ~del) | add``. Static atoms (of predicates no action changes) are not in
the state; :meth:`Task.holds` still answers for them.

Applicable actions come from a trigger index, not a scan: each ground action
is filed under one of its positive preconditions (the one shared by the fewest
actions), so a state only looks at actions triggered by its true atoms and
checks those candidates' full preconditions in one vectorized gather.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hybrid.symbolic.adl import holds
from hybrid.symbolic.extension import Extension
from hybrid.symbolic.grounding import Grounding
from hybrid.symbolic.kinematics import KinematicStructure

State = int  # bitset over Task.atom ids; see the module docstring

_MASK_CACHE = 50_000
_and_reduce = np.logical_and.reduce
_or_reduce = np.logical_or.reduce
_NAME_RE = re.compile(r"^\(\s*([^\s()]+)((?:\s+[^\s()]+)*)\s*\)$")


@dataclass
class Rollout:
    """A random walk: the actions taken and the state reached."""

    actions: list[int]
    state: State
    dead_end: bool  # stopped because nothing was applicable


class Task:
    """A grounded PDDL problem. Build it with :func:`hybrid.symbolic.load_task`."""

    def __init__(self, g: Grounding, extension: Extension, up_problem, domain_path: Path,
                 problem_path: Path, parse_time_s: float = 0.0, ground_time_s: float = 0.0):
        self._g = g
        self.extension = extension
        self.up_problem = up_problem
        self.domain_path = Path(domain_path)
        self.problem_path = Path(problem_path)
        self.parse_time_s = parse_time_s
        self.ground_time_s = ground_time_s
        self.objects: dict[str, str] = dict(zip(g.objects, g.obj_type))
        self.types: dict[str, str | None] = dict(g.types)
        self._oid = {n: i for i, n in enumerate(g.objects)}
        self._pid = {n: i for i, n in enumerate(g.preds)}
        self._sid = {sc.name: i for i, sc in enumerate(g.schemas)}
        F = g.num_atoms
        self._F = F
        self._nbytes = (F + 2 + 7) // 8
        self.warnings: list[str] = []
        # ADL / derived predicates: the general successor (the STRIPS bitset path otherwise)
        self._has_derived = bool(len(g.derived))
        self._cond = g.cond_effects
        self._pre_formula = g.pre_formula
        self._needs_formula = np.zeros(g.num_actions + 1, dtype=bool)
        if g.pre_formula:
            self._needs_formula[np.fromiter(g.pre_formula, dtype=np.int64)] = True
        init = g.init
        if self._has_derived:
            init = np.concatenate([g.init, [True, False]])
            self._close(init)
            init = init[:F]
        self.init: State = self._to_state(init)
        self.has_goal: bool = g.has_goal
        self._goal_pos = self._mask(g.goal_pos)
        self._goal_neg = self._mask(g.goal_neg)
        self._build_trigger_index()
        self._masks: dict[int, tuple[int, int]] = {}
        self.cache: dict[str, object] = {}  # derived structures (e.g. heuristics' arrays)
        self._fixed = self._fixed_objects()

    # ------------------------------------------------------------------ basics
    @property
    def num_actions(self) -> int:
        return self._g.num_actions

    @property
    def num_atoms(self) -> int:
        return self._F

    @property
    def grounding(self) -> Grounding:
        """The raw arrays (for heuristics and benchmarks)."""
        return self._g

    def schema_counts(self) -> dict[str, int]:
        """Ground actions per action schema."""
        off = self._g.offsets
        return {sc.name: int(off[i + 1] - off[i]) for i, sc in enumerate(self._g.schemas)}

    def action_cost(self, a: int) -> float:
        return float(self._g.cost[a])

    def action_name(self, a: int) -> str:
        """PDDL form, e.g. ``(pick c1 side)``."""
        g = self._g
        if not 0 <= a < g.num_actions:
            raise IndexError(f"action index {a} out of range (0..{g.num_actions - 1})")
        s = int(np.searchsorted(g.offsets, a, side="right") - 1)
        sc = g.schemas[s]
        args = sc.args[a - g.offsets[s]]
        return "(" + " ".join([sc.name, *(g.objects[i] for i in args)]) + ")"

    def action_index(self, name: str) -> int:
        """Inverse of :meth:`action_name` (case-insensitive); KeyError if no such ground action."""
        m = _NAME_RE.match(name.strip().lower())
        if not m:
            raise KeyError(f"not an action in PDDL form: {name!r}")
        s = self._sid.get(m.group(1))
        if s is None:
            raise KeyError(f"no action schema '{m.group(1)}'")
        g, sc = self._g, self._g.schemas[s]
        try:
            args = [self._oid[x] for x in m.group(2).split()]
        except KeyError as exc:
            raise KeyError(f"unknown object {exc} in {name!r}") from None
        if len(args) != len(sc.params):
            raise KeyError(f"'{sc.name}' takes {len(sc.params)} arguments: {name!r}")
        k = 0
        for x in args:
            k = k * g.radix + x
        pos = int(np.searchsorted(sc.keys, k))
        if pos >= len(sc.keys) or sc.keys[pos] != k:
            raise KeyError(f"no ground action {name!r} (types or static preconditions exclude it)")
        return int(g.offsets[s] + pos)

    # ------------------------------------------------------------------ atoms
    def atom_name(self, i: int) -> str:
        g = self._g
        args = [g.objects[x] for x in g.atom_args[i] if x >= 0]
        return "(" + " ".join([g.preds[int(g.atom_pred[i])], *args]) + ")"

    def _parse_atom(self, atom: str) -> tuple[int, list[int]]:
        m = _NAME_RE.match(atom.strip().lower())
        if not m or m.group(1) not in self._pid:
            raise KeyError(f"not an atom of a declared predicate: {atom!r}")
        p = self._pid[m.group(1)]
        try:
            args = [self._oid[x] for x in m.group(2).split()]
        except KeyError as exc:
            raise KeyError(f"unknown object {exc} in {atom!r}") from None
        if len(args) != self._g.arity[p]:
            raise KeyError(f"'{m.group(1)}' takes {self._g.arity[p]} arguments: {atom!r}")
        return p, args

    def atom_index(self, atom: str) -> int | None:
        """Id of a fluent atom in the state bitset, or None (static or never relevant)."""
        p, args = self._parse_atom(atom)
        k = self._g.key(p, args)
        pos = int(np.searchsorted(self._g.atom_keys, k))
        if pos < self._F and self._g.atom_keys[pos] == k:
            return pos
        return None

    def holds(self, state: State, atom: str) -> bool:
        """Truth of an atom such as ``"(on c1 side)"``, static atoms included."""
        p, args = self._parse_atom(atom)
        g = self._g
        if g.static[p]:
            sk = g.static_keys[p]
            k = g.key(p, args)
            return bool(len(sk)) and bool(np.isin(k, sk))
        i = self.atom_index(atom)
        return i is not None and bool((state >> i) & 1)

    def atoms(self, state: State) -> set[str]:
        """The true fluent atoms, e.g. ``{"(on c1 side)", "(handempty)"}``."""
        return {self.atom_name(int(i)) for i in np.flatnonzero(self.bits(state)[: self._F])}

    def state_from_atoms(self, atoms: Iterable[str]) -> State:
        """A state from fluent atom strings (statics are not part of states)."""
        s = 0
        for atom in atoms:
            i = self.atom_index(atom)
            if i is None:
                p, _ = self._parse_atom(atom)
                if self._g.static[p]:
                    continue
                raise KeyError(f"atom {atom!r} is not relevant to any action or the goal")
            s |= 1 << i
        return s

    # ------------------------------------------------------------------ states
    def bits(self, state: State) -> np.ndarray:
        """The state as a bool array of length num_atoms + 2 (slot F true, F+1 false)."""
        raw = np.frombuffer(state.to_bytes(self._nbytes, "little"), dtype=np.uint8)
        b = np.unpackbits(raw, bitorder="little", count=self._F + 2).view(bool)
        b[self._F] = True
        b[self._F + 1] = False
        return b

    def _to_state(self, b: np.ndarray) -> State:
        return int.from_bytes(np.packbits(b[: self._F], bitorder="little").tobytes(), "little")

    @staticmethod
    def _mask(ids: np.ndarray) -> int:
        s = 0
        for i in np.asarray(ids).tolist():
            s |= 1 << i
        return s

    def is_goal(self, state: State) -> bool:
        """All goal literals hold (True everywhere when the problem has no goal)."""
        if self._g.goal_false:
            return False
        if not ((state & self._goal_pos) == self._goal_pos and not (state & self._goal_neg)):
            return False
        return self._g.goal_formula is None or holds(self._g.goal_formula, self.bits(state))

    @property
    def features(self) -> tuple[str, ...]:
        """What beyond typed STRIPS the task uses ("conditional effects", ...)."""
        return self._g.features

    # ------------------------------------------------------------------ ADL
    def _close(self, b: np.ndarray) -> None:
        """The derived atoms of a bool state array, in place: stratum by stratum, the
        least fixpoint of the ground rules (each round one vectorized pass)."""
        g = self._g
        b[g.derived_atoms] = False
        for L in g.derived:
            while True:
                ok = ~b[L.head]
                if L.pos.shape[1]:
                    ok &= _and_reduce(b[L.pos], axis=1)
                if L.neg.shape[1]:
                    ok &= ~_or_reduce(b[L.neg], axis=1)
                new = L.head[ok]
                if L.other:
                    extra = [h for h, f in L.other if not b[h] and holds(f, b)]
                    if extra:
                        new = np.concatenate([new, np.array(extra, dtype=np.int64)])
                if not len(new):
                    break
                b[new] = True

    def _apply_bits(self, b: np.ndarray, a: int) -> np.ndarray:
        """The successor of a bool state array (a new array): conditional effects are
        evaluated in ``b``, deletes before adds, then the derived atoms."""
        g = self._g
        nb = b.copy()
        fired = []
        for c in self._cond.get(a, ()):
            if b[c.pos].all() and not b[c.neg].any() and (c.rest is None or holds(c.rest, b)):
                fired.append(c)
        nb[g.del_idx[g.del_ptr[a]:g.del_ptr[a + 1]]] = False
        for c in fired:
            nb[c.dele] = False
        nb[g.add_idx[g.add_ptr[a]:g.add_ptr[a + 1]]] = True
        for c in fired:
            nb[c.add] = True
        if self._has_derived:
            self._close(nb)
        return nb

    def relaxed_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The delete relaxation as (pre (A', w), cost, add_ptr, add_idx, owner).

        For STRIPS these are the grounding's arrays and owner is the identity; a
        conditional effect adds a pseudo-action (the action's preconditions and
        the effect's positive condition, its adds, the action's cost) and a
        derived rule one of cost 0 (owner -1). Negative and residual conditions
        are ignored, as negative preconditions are."""
        r = self.cache.get("relaxed_arrays")
        if r is not None:
            return r  # type: ignore[return-value]
        g, F = self._g, self._F
        A = g.num_actions
        if not self._cond and not self._has_derived:
            r = (g.pre_pos, g.cost, g.add_ptr, g.add_idx, np.arange(A, dtype=np.int64))
            self.cache["relaxed_arrays"] = r
            return r
        pres: list[np.ndarray] = []
        adds: list[np.ndarray] = []
        costs: list[float] = []
        owners: list[int] = []
        for a, lst in self._cond.items():
            base = g.pre_pos[a][g.pre_pos[a] != F]  # F+1 (never) stays
            for c in lst:
                if len(c.add):
                    pres.append(np.union1d(base, c.pos))
                    adds.append(c.add)
                    costs.append(float(g.cost[a]))
                    owners.append(a)
        for L in g.derived:
            for i in range(len(L.head)):
                p = L.pos[i]
                pres.append(p[p < F])
                adds.append(L.head[i:i + 1])
                costs.append(0.0)
                owners.append(-1)
        w = max([g.pre_pos.shape[1]] + [len(p) for p in pres])
        P = np.full((A + len(pres), w), F, dtype=np.int64)
        P[:A, :g.pre_pos.shape[1]] = g.pre_pos
        for i, p in enumerate(pres):
            P[A + i, :len(p)] = p
        counts = np.r_[np.diff(g.add_ptr), [len(x) for x in adds]].astype(np.int64)
        ptr = np.zeros(len(counts) + 1, dtype=np.int64)
        ptr[1:] = np.cumsum(counts)
        idx = np.concatenate([g.add_idx, *adds]).astype(np.int64) if adds else g.add_idx
        r = (P, np.r_[g.cost, costs], ptr, idx, np.r_[np.arange(A), owners].astype(np.int64))
        self.cache["relaxed_arrays"] = r
        return r

    def _build_trigger_index(self) -> None:
        """File each action under its positive precondition shared by the fewest actions.

        The precondition columns are reordered by that fan-out too, so column 1
        is the next most selective atom: a cheap first filter on the candidates
        before the full check."""
        g, F = self._g, self._F
        pp = g.pre_pos
        fan = np.bincount(pp.ravel(), minlength=F + 2).astype(np.int64)
        fan[F:] = np.iinfo(np.int64).max  # the padding slots: not real preconditions
        order_cols = np.argsort(fan[pp], axis=1, kind="stable")
        pp = np.take_along_axis(pp, order_cols, axis=1)
        self._pp = np.ascontiguousarray(pp)
        self._pp1 = np.ascontiguousarray(pp[:, 1]) if pp.shape[1] > 1 else None
        self._pn = np.ascontiguousarray(g.pre_neg)
        self._pn0 = np.ascontiguousarray(g.pre_neg[:, 0]) if g.pre_neg.shape[1] == 1 else None
        self._file_triggers(np.ones(len(pp), dtype=bool))
        self._add_ptr = g.add_ptr.tolist()
        self._del_ptr = g.del_ptr.tolist()

    def _file_triggers(self, keep: np.ndarray) -> None:
        """The trigger index over the actions in ``keep``: each under its first
        (most selective) positive precondition."""
        F, pp = self._F, self._pp
        trig = pp[:, 0] if len(pp) else np.zeros(0, np.int64)
        order = np.flatnonzero(keep)[np.argsort(trig[keep], kind="stable")]
        self._trig_act = order.astype(np.int64)
        self._trig_ptr = np.searchsorted(trig[order], np.arange(F + 2)).astype(np.int64)
        self._has_trig = (self._trig_ptr[1:F + 1] - self._trig_ptr[:F]) > 0
        self._free = order[trig[order] == F]  # no positive precondition: always candidates

    def prune_unreachable(self, reachable: np.ndarray) -> int:
        """Leave out of the applicable-action index every action with a positive
        precondition outside ``reachable`` (atoms reachable from the initial state
        in the delete relaxation, as the heuristics compute them): such an action
        is applicable in no state reachable from the initial one, and on large
        tasks most ground actions are of this kind (woodworking: 123k of 131k).
        After this, :meth:`applicable` is exact for reachable states only (search
        visits no other). Returns how many actions remain."""
        ok = np.r_[np.asarray(reachable[: self._F], dtype=bool), True, False]
        keep = ok[self._pp].all(axis=1) if len(self._pp) else np.zeros(0, dtype=bool)
        if not keep.all():
            self._file_triggers(keep)
        self.cache["pruned_actions"] = int((~keep).sum())
        return int(keep.sum())

    def _applicable_bits(self, b: np.ndarray) -> np.ndarray:
        """Applicable ground actions for a bool state array (not sorted).

        Called once per rollout step, so it is written for few numpy calls:
        the per-call overhead, not the element work, dominates at these sizes."""
        true = (b[: self._F] & self._has_trig).nonzero()[0]
        ptr, acts = self._trig_ptr, self._trig_act
        k = len(true)
        if k == 1:
            t = int(true[0])
            cand = acts[ptr[t]:ptr[t + 1]]
        elif k == 0:
            cand = acts[:0]
        elif k <= 4:
            cand = np.concatenate([acts[ptr[t]:ptr[t + 1]] for t in true.tolist()])
        else:
            lo = ptr[true]
            n = ptr[true + 1] - lo
            # concatenated ranges [lo_i, lo_i + n_i) without a Python loop
            cand = acts[np.repeat(lo - n.cumsum() + n, n) + np.arange(int(n.sum()))]
        if len(self._free):
            cand = np.concatenate([cand, self._free])
        if self._pp1 is not None:
            cand = cand[b[self._pp1[cand]]]
        ok = _and_reduce(b[self._pp[cand]], axis=1)
        if self._pn0 is not None:
            ok &= ~b[self._pn0[cand]]
        else:
            ok &= ~_or_reduce(b[self._pn[cand]], axis=1)
        out = cand[ok]
        if self._pre_formula:
            nf = self._needs_formula[out]
            if nf.any():
                pf = self._pre_formula
                keep = ~nf
                keep[nf] = [holds(pf[int(a)], b) for a in out[nf].tolist()]
                out = out[keep]
        return out

    def applicable(self, state: State) -> Sequence[int]:
        """Indices of the ground actions applicable in ``state``, ascending."""
        out = self._applicable_bits(self.bits(state))
        out.sort()
        return out.tolist()

    def is_applicable(self, state: State, a: int) -> bool:
        b = self.bits(state)
        g = self._g
        ok = bool(b[g.pre_pos[a]].all() and not b[g.pre_neg[a]].any())
        if ok and a in self._pre_formula:
            ok = holds(self._pre_formula[a], b)
        return ok

    def _effect_masks(self, a: int) -> tuple[int, int]:
        m = self._masks.get(a)
        if m is None:
            g = self._g
            add = self._mask(g.add_idx[g.add_ptr[a]:g.add_ptr[a + 1]])
            dele = self._mask(g.del_idx[g.del_ptr[a]:g.del_ptr[a + 1]])
            m = (add, ~dele)
            if len(self._masks) >= _MASK_CACHE:  # bounded: 2 big ints of F bits per entry
                self._masks.clear()
            self._masks[a] = m
        return m

    def successor(self, state: State, a: int) -> State:
        """The state after ``a`` (delete effects first, then add effects, as in PDDL).
        Does not check applicability (see :meth:`is_applicable`)."""
        a = int(a)
        if self._has_derived or a in self._cond:
            return self._to_state(self._apply_bits(self.bits(state), a))
        add, keep = self._effect_masks(a)
        return (state & keep) | add

    def rollout(self, rng: np.random.Generator, max_steps: int, state: State | None = None,
                until_goal: bool = False) -> Rollout:
        """A uniformly random walk of up to ``max_steps`` actions.

        Works on a bool array in place (no big-int conversions per step); this is
        the inner loop of MCTS-style search and of the symbolic benchmark."""
        g = self._g
        b = self.bits(self.init if state is None else state).copy()
        taken: list[int] = []
        dead = False
        aptr, aidx, dptr, didx = self._add_ptr, g.add_idx, self._del_ptr, g.del_idx
        u = rng.random(max_steps)  # one draw per step, batched (Generator calls are slow)
        for i in range(max_steps):
            if until_goal and self.is_goal(self._to_state(b)):
                break
            app = self._applicable_bits(b)
            if len(app) == 0:
                dead = True
                break
            a = int(app[int(u[i] * len(app))])
            if self._has_derived or a in self._cond:
                b = self._apply_bits(b, a)
                taken.append(a)
                continue
            b[didx[dptr[a]:dptr[a + 1]]] = False
            b[aidx[aptr[a]:aptr[a + 1]]] = True
            taken.append(a)
        return Rollout(taken, self._to_state(b), dead)

    # ------------------------------------------------------------------ kinematics
    def _fixed_objects(self) -> frozenset[str]:
        return frozenset(self._of_types(set(self.extension.fixed_types)))

    def _of_types(self, types: set[str]) -> set[str]:
        out = set()
        for name, t0 in self.objects.items():
            t: str | None = t0
            while t is not None:
                if t in types:
                    out.add(name)
                    break
                t = self.types.get(t)
        return out

    @property
    def geometric_objects(self) -> frozenset[str]:
        """The objects a scene must give geometry: every argument of a support relation,
        the held argument of a grasp, every movable one, and objects of fixed types, in
        any reachable atom; never an object of an ``abstract`` type. Without the
        extension (classical PDDL given a scene), every object."""
        cached = self.cache.get("geometric_objects")
        if isinstance(cached, frozenset):
            return cached
        ext = self.extension
        if not ext.declared:
            out = frozenset(self.objects)
        else:
            g = self._g
            names = set(self._fixed)
            for preds, cols in ((ext.support, None), (ext.grasp, 1), (ext.movable, 1)):
                for pred in preds:
                    p = self._pid.get(pred)
                    if p is None:
                        continue
                    if g.static[p]:
                        names.update(x for t in self._true_tuples(self.init, pred) for x in t[:cols])
                    else:
                        args = g.atom_args[g.atom_pred == p][:, : (cols or g.atom_args.shape[1])]
                        names.update(g.objects[i] for i in np.unique(args[args >= 0]))
            out = frozenset(names - self.abstract_objects)
        self.cache["geometric_objects"] = out
        return out

    @property
    def abstract_objects(self) -> frozenset[str]:
        """Objects of a type the domain declares ``abstract`` (no geometry)."""
        return frozenset(self._of_types(set(self.extension.abstract_types)))

    def _true_tuples(self, state: State, pred: str) -> list[tuple[str, ...]]:
        g = self._g
        p = self._pid[pred]
        if g.static[p]:
            keys = g.static_keys[p]
            ar = g.arity[p]
            cols = [(keys // g.radix ** (g.max_arity - 1 - j)) % g.radix for j in range(ar)]
            return [tuple(g.objects[int(c[r])] for c in cols) for r in range(len(keys))]
        b = self.bits(state)[: self._F]
        sel = np.flatnonzero(b & (g.atom_pred == p))
        return [tuple(g.objects[x] for x in g.atom_args[i] if x >= 0) for i in sel]

    def kinematics(self, state: State) -> KinematicStructure:
        """The support forest, held object and movable set that ``state`` implies."""
        ext = self.extension
        supports: dict[str, list[str]] = {}
        for pred in ext.support:
            for x, y in self._true_tuples(state, pred):
                supports.setdefault(x, []).append(y)
        held = sorted({t[0] for pred in ext.grasp for t in self._true_tuples(state, pred)})
        movable = frozenset(t[0] for pred in ext.movable for t in self._true_tuples(state, pred))
        return KinematicStructure(
            supports={x: tuple(sorted(set(ys))) for x, ys in sorted(supports.items())},
            held=held[0] if held else None,
            movable=movable,
            fixed=self._fixed,
            objects=tuple(self.objects),
        )

    def __repr__(self) -> str:
        return (f"Task({self.problem_path.name}: {len(self.objects)} objects, "
                f"{self.num_actions} ground actions, {self._F} atoms)")

