"""Random instances and scenes for the single-table domains: blocksworld and cup.

The tower domain has two tables (pieces start on ``side``, the tower goes on
``target``; :mod:`hybrid.world.tower`). The blocksworld and cup domains have ONE
fixed object, ``table`` (type ``surface``): pieces start on it and the plan
builds on it. Its layout follows the tower scenes' conventions so the default
robot (base home at (-0.1, 0)) reaches it as it reaches the tower's target table:

- the table is a 0.04 m slab of 1.6 x 2.4 m centred at (0.9, 0), top at z = 0.6
  (the tower tables' working height): x in [0.1, 1.7] in front of the robot, about
  the tower's side table in size (it holds the pieces AND the structure), its
  centre 1 m from the base home (the arm reaches 1.1 m; the base drives);
- a 0.5 x 0.5 m *build area* at the table centre is kept free at the start. The
  end-state optimization pulls placed objects towards their supporter's centre
  (the tower objective's centring term), so starting pieces there would only put
  an obstacle where every structure is first tried.

Pieces are *stacks*: a list of items bottom first, centred on one (x, y, yaw).
A blocksworld state is a set of stacks of cubes; a cup instance starts with
every piece alone on the table (stacks of one). The stacks' footprints are laid
out without overlap by rejection sampling, as in the tower generator, with a
shelf-packing fallback (about 40 cup-domain pieces fit).

Determinism: one ``numpy.random.default_rng(seed)`` stream consumed in a fixed
order, numbers written with a fixed format: same arguments, byte-identical files.

:func:`scene_for_task` builds a scene for a hand-written problem of either
domain from its ``:init`` (object types give the shapes, ``on`` facts the
stacks); it made the committed ``geometry/blocks-*.yaml`` and ``cup-*.yaml``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hybrid.errors import InputError
from hybrid.world.tower import (
    BOARD_THICKNESS,
    COLORS,
    CYL_HEIGHT,
    CYL_RADIUS,
    GAP,
    TABLE_THICKNESS,
    TABLE_TOP,
    _corners,
    _fmt,
    _r,
    _vec,
    _wrap,
    draw_pieces,
    scatter,
)

TABLE_NAME = "table"
TABLE_SIZE = (1.6, 2.4)
TABLE_CENTER = (0.9, 0.0)
BUILD_AREA = (0.5, 0.5)  # kept free at the table centre at the start
BLOCK_SIDE = 0.1  # blocksworld cubes (and blocks of hand-written cup problems)
CUP_RADIUS, CUP_HEIGHT = 0.04, 0.1
MAX_BLOCKS = 30  # a 30-block stack tops out at 3.6 m, within the lift's reach
MAX_CUP_OBJECTS = 60
DEFAULT_CUP_BLOCKS = 0.25  # share of blocks among the cup domain's support pieces

ITEM_COLORS = {**COLORS, "cup": (0.9, 0.9, 1.0)}


@dataclass(frozen=True)
class Item:
    """One movable object: kind block | board | cylinder | cup."""

    name: str
    kind: str
    size: tuple[float, ...]  # box: full sizes; cylinder, cup: (radius, height)

    @property
    def shape(self) -> str:
        return {"cylinder": "cylinder", "cup": "cup"}.get(self.kind, "box")

    @property
    def height(self) -> float:
        return self.size[1] if self.shape in ("cylinder", "cup") else self.size[2]

    @property
    def round(self) -> bool:
        return self.shape in ("cylinder", "cup")

    def half_xy(self) -> tuple[float, float]:
        if self.round:
            return (self.size[0], self.size[0])
        return (self.size[0] / 2, self.size[1] / 2)


Stack = list[Item]  # bottom first


@dataclass(frozen=True)
class Instance:
    """A generated problem: its name, PDDL text and scene text."""

    name: str
    pddl: str
    scene: str
    stacks: tuple[tuple[Item, ...], ...]
    goal: tuple[tuple[str, ...], ...] = ()  # blocksworld: goal stacks (names, bottom first)


# ----------------------------------------------------------------------------- layout


def _stack_footprint(stack: Sequence[Item]) -> tuple[float, float]:
    """Half extents covering every item of the stack (they share one yaw)."""
    return (max(it.half_xy()[0] for it in stack), max(it.half_xy()[1] for it in stack))


def layout_stacks(rng: np.random.Generator, stacks: Sequence[Sequence[Item]],
                  field: str = "--objects") -> list[tuple[float, float, float]]:
    """Non-overlapping (x, y, yaw) per stack on the table, outside the build area.

    Random first (largest footprints first, uniform position and yaw, round
    stacks keep yaw 0; the build area enters as an already placed footprint);
    when some stack finds no free spot in MAX_TRIES draws, all stacks are packed
    on shelves instead (deterministic, axis-aligned, around the build area).
    Raises InputError when neither fits.
    """
    poses = _random_layout(rng, stacks)
    if poses is None:
        poses = _shelf_layout(stacks)
    if poses is None:
        n = sum(len(s) for s in stacks)
        raise InputError(
            f"cannot lay out {len(stacks)} stacks ({n} pieces) on the {TABLE_SIZE[0]} x "
            f"{TABLE_SIZE[1]} m table outside its {BUILD_AREA[0]} x {BUILD_AREA[1]} m build "
            "area without overlap; use fewer objects", field=field)
    return poses


def _random_layout(rng: np.random.Generator,
                   stacks: Sequence[Sequence[Item]]) -> list[tuple[float, float, float]] | None:
    build = _corners(*TABLE_CENTER, 0.0, BUILD_AREA[0] / 2, BUILD_AREA[1] / 2)
    return scatter(rng, [_stack_footprint(s) for s in stacks],
                   [all(it.round for it in s) for s in stacks], TABLE_CENTER, TABLE_SIZE, [build])


def _shelf_layout(stacks: Sequence[Sequence[Item]]) -> list[tuple[float, float, float]] | None:
    """Next-fit decreasing shelves along x, stacked in y; a shelf whose band
    crosses the build area skips its x interval. Each footprint is turned (yaw 0
    or pi/2) to take the least shelf length that fits the shelf's depth."""
    lo = [TABLE_CENTER[k] - TABLE_SIZE[k] / 2 + GAP for k in (0, 1)]
    hi = [TABLE_CENTER[k] + TABLE_SIZE[k] / 2 - GAP for k in (0, 1)]
    bx = (TABLE_CENTER[0] - BUILD_AREA[0] / 2 - GAP, TABLE_CENTER[0] + BUILD_AREA[0] / 2 + GAP)
    by = (TABLE_CENTER[1] - BUILD_AREA[1] / 2 - GAP, TABLE_CENTER[1] + BUILD_AREA[1] / 2 + GAP)
    halves = [_stack_footprint(s) for s in stacks]
    sides = [sorted((2 * h[0], 2 * h[1])) for h in halves]
    order = sorted(range(len(stacks)), key=lambda i: (-sides[i][0], -sides[i][1], i))
    eps = 1e-12
    poses: dict[int, tuple[float, float, float]] = {}
    y0, depth, t = lo[1], 0.0, lo[0]
    for i in order:
        short, long_ = sides[i]
        while True:
            if depth == 0.0:
                depth = short
            d_y, d_x = (long_, short) if long_ <= depth + eps else (short, long_)
            if y0 + d_y > hi[1] + eps:
                return None
            if y0 < by[1] and y0 + depth > by[0] and t < bx[1] and t + d_x > bx[0]:
                t = bx[1]  # this shelf crosses the build area: jump over it
            if t + d_x <= hi[0] + eps:
                break
            if t == lo[0]:
                return None  # does not fit even on an empty shelf
            y0, depth, t = y0 + depth + GAP, 0.0, lo[0]
        hx = halves[i][0]
        yaw = 0.0 if abs(2 * hx - d_x) < 1e-12 or all(it.round for it in stacks[i]) else math.pi / 2
        poses[i] = (_r(t + d_x / 2), _r(y0 + d_y / 2), _r(yaw))
        t += d_x + GAP
    return [poses[i] for i in range(len(stacks))]


# ----------------------------------------------------------------------------- text


def scene_text(stacks: Sequence[Sequence[Item]], poses: Sequence[tuple[float, float, float]],
               header: str) -> str:
    """The scene YAML (hand-formatted, like the tower's, so the bytes are fixed).

    Items of a stack share the stack's (x, y, yaw); each rests on the one below:
    centre z = top of the one below + own height / 2."""
    lines = [f"# {line}" for line in header.splitlines()]
    lines += [
        "# Conventions: position = shape centre, box size = full (sx, sy, sz),",
        "# cylinder and cup size = (radius, height), yaw about world z. Table top at z = 0.6.",
        "robot: default",
        "objects:",
        (f"  {TABLE_NAME}: {{shape: box, size: {_vec((*TABLE_SIZE, TABLE_THICKNESS))}, "
        f"position: {_vec((*TABLE_CENTER, TABLE_TOP - TABLE_THICKNESS / 2))}, fixed: true, "
        f"color: {_vec(COLORS['table'])}}}"),
    ]
    rows: list[tuple[str, str]] = []
    for stack, (x, y, yaw) in zip(stacks, poses):
        z = TABLE_TOP
        for it in stack:
            color = ITEM_COLORS[it.kind]
            rows.append((it.name, (f"  {it.name}: {{shape: {it.shape}, size: {_vec(it.size)}, "
                         f"position: {_vec((x, y, z + it.height / 2))}, yaw: {_fmt(yaw)}, "
                         f"color: {_vec(color)}}}")))
            z += it.height
    rows.sort(key=lambda r: _name_key(r[0]))
    lines += [r[1] for r in rows]
    return "\n".join(lines) + "\n"


def _name_key(name: str) -> tuple[str, int, str]:
    """b2 before b10: letters, then the trailing number."""
    head = name.rstrip("0123456789")
    tail = name[len(head):]
    return (head, int(tail) if tail else -1, name)


def _facts_block(head: str, facts: list[str]) -> list[str]:
    body = _wrap(facts, " " * 9)
    body[0] = f"  ({head} " + body[0].lstrip()
    body[-1] += ")"
    return body


def _on_facts(stacks: Sequence[Sequence[str]]) -> list[str]:
    out = []
    for s in stacks:
        out += [f"(on {s[0]} {TABLE_NAME})"] + [f"(on {a} {b})" for b, a in itertools.pairwise(s)]
    return out


# ----------------------------------------------------------------------------- blocksworld


def random_stacks(rng: np.random.Generator, names: Sequence[str]) -> list[list[str]]:
    """A random blocksworld state: blocks in random order, each put on the table
    or on top of one of the existing stacks, all choices equally likely. (Not
    uniform over states, but every state has positive probability.)"""
    stacks: list[list[str]] = []
    for i in rng.permutation(len(names)):
        k = int(rng.integers(len(stacks) + 1))
        if k == len(stacks):
            stacks.append([names[i]])
        else:
            stacks[k].append(names[i])
    return sorted(stacks, key=lambda s: _name_key(s[0]))


def blocks_pddl(name: str, init: Sequence[Sequence[str]], goal: Sequence[Sequence[str]],
                header: str) -> str:
    """A problem for pddl/blocksworld/domain.pddl; the goal fixes every `on`."""
    blocks = sorted((b for s in init for b in s), key=_name_key)
    lines = [f"; {line}" for line in header.splitlines()]
    lines += [f"(define (problem {name})", "  (:domain blocksworld)",
              f"  (:objects {TABLE_NAME} - surface"]
    lines += _wrap(blocks + ["- block)"], " " * 12)
    lines += _facts_block(":init", ["(handempty)"] + _on_facts(init) + [f"(clear {s[-1]})" for s in init])
    goal_facts = _on_facts(goal)
    lines += _facts_block(":goal", ["(and " + goal_facts[0]] + goal_facts[1:])
    lines[-1] += ")"
    lines.append(")")
    return "\n".join(lines) + "\n"


def _cube(name: str) -> Item:
    return Item(name, "block", (BLOCK_SIDE, BLOCK_SIDE, BLOCK_SIDE))


def generate_blocksworld(n: int, seed: int) -> Instance:
    """Random initial stacks and a different random goal configuration of n cubes."""
    if not 1 <= n <= MAX_BLOCKS:
        raise InputError(f"--blocks must be between 1 and {MAX_BLOCKS}, got {n}", field="--blocks")
    if seed < 0:
        raise InputError(f"--seed must be non-negative, got {seed}", field="--seed")
    rng = np.random.default_rng(seed)
    names = [f"b{i + 1}" for i in range(n)]
    init = random_stacks(rng, names)
    goal = random_stacks(rng, names)
    for _ in range(100):  # a goal that already holds is no problem (possible only for n = 1)
        if n == 1 or goal != init:
            break
        goal = random_stacks(rng, names)
    stacks = [[_cube(b) for b in s] for s in init]
    poses = layout_stacks(rng, stacks, field="--blocks")
    name = f"blocks-gen-{n}-s{seed}"
    header = (f"generated by: hybrid generate blocksworld --blocks {n} --seed {seed}\n"
              f"instance {name} for pddl/blocksworld/domain.pddl: {len(init)} initial stacks, "
              f"{len(goal)} goal stacks")
    return Instance(name, blocks_pddl(name, init, goal, header), scene_text(stacks, poses, header),
                    tuple(tuple(s) for s in stacks), tuple(tuple(s) for s in goal))


# ----------------------------------------------------------------------------- cup


def cup_pddl(name: str, pieces: Sequence[Item], cup: str, header: str) -> str:
    """A problem for pddl/cup/domain.pddl: everything on the table, posts ordered by lt."""
    by = {k: sorted((p.name for p in pieces if p.kind == k), key=_name_key)
          for k in ("cylinder", "block", "board")}
    posts = by["cylinder"] + by["block"]
    lines = [f"; {line}" for line in header.splitlines()]
    lines += [f"(define (problem {name})", "  (:domain cup)", f"  (:objects {TABLE_NAME} - surface"]
    for kind in ("cylinder", "block", "board"):
        if by[kind]:
            lines += _wrap(by[kind] + [f"- {kind}"], " " * 12)
    lines.append(" " * 12 + f"{cup} - container)")
    facts = ["(handempty)"] + [f"(on {x} {TABLE_NAME})" for k in ("cylinder", "block", "board")
                               for x in by[k]] + [f"(on {cup} {TABLE_NAME})"]
    facts += [f"(lt {p} {q})" for i, p in enumerate(posts) for q in posts[i + 1:]]
    lines += _facts_block(":init", facts)
    lines += ["  ; the objective (cup-height) is on the final geometry; symbolically only an empty hand",
              "  (:goal (handempty))", ")"]
    return "\n".join(lines) + "\n"


def generate_cup(n: int, seed: int, blocks: float = DEFAULT_CUP_BLOCKS) -> Instance:
    """n support pieces (the tower's paper distribution, a share ``blocks`` of
    them cubes) and one cup, all on the table."""
    if not 1 <= n <= MAX_CUP_OBJECTS:
        raise InputError(f"--objects must be between 1 and {MAX_CUP_OBJECTS}, got {n}", field="--objects")
    if not 0.0 <= blocks < 1.0 or math.isnan(blocks):
        raise InputError(f"--blocks is a probability in [0, 1), got {blocks}", field="--blocks")
    if seed < 0:
        raise InputError(f"--seed must be non-negative, got {seed}", field="--seed")
    rng = np.random.default_rng(seed)
    pieces = [Item(p.name, p.kind, p.size) for p in draw_pieces(rng, n, blocks)]
    pieces.append(Item("cup", "cup", (CUP_RADIUS, CUP_HEIGHT)))
    stacks = [[p] for p in pieces]
    poses = layout_stacks(rng, stacks)
    name = f"cup-gen-{n}-s{seed}"
    args = f"--objects {n} --seed {seed}" + (f" --blocks {blocks:g}" if blocks != DEFAULT_CUP_BLOCKS else "")
    header = (f"generated by: hybrid generate cup {args}\n"
              f"instance {name} for pddl/cup/domain.pddl: {n} pieces and the cup")
    return Instance(name, cup_pddl(name, pieces[:-1], "cup", header), scene_text(stacks, poses, header),
                    tuple(tuple(s) for s in stacks))


# ----------------------------------------------------------------------------- hand-written problems

#: PDDL type (or an ancestor) -> item kind; the first match walking up the hierarchy
TYPE_KINDS = {"cylinder": "cylinder", "block": "block", "board": "board", "container": "cup"}


def _kind_of(task: Any, name: str) -> str | None:
    t: str | None = task.objects[name]
    while t is not None:
        if t in TYPE_KINDS:
            return TYPE_KINDS[t]
        t = task.types.get(t)
    return None


def scene_for_task(task: Any, seed: int = 0, header: str | None = None) -> str:
    """A scene for a hand-written blocksworld or cup problem, from its initial state.

    ``task`` is a :class:`hybrid.symbolic.Task`. Its one fixed object becomes the
    table; objects of type block (cube of BLOCK_SIDE), cylinder (the tower's
    cylinder), board (the paper's random board size) and container (the cup) are
    stacked as the initial ``on`` facts say. Supported: chains on the table (each
    object on one supporter, carrying at most one). Raises InputError otherwise.
    """
    problem = task.problem_path
    ks = task.kinematics(task.init)
    fixed = sorted(ks.fixed & set(task.objects))
    if len(fixed) != 1:
        raise InputError(f"a single-table scene needs exactly one fixed object, found {fixed or 'none'}",
                         file=problem)
    table = fixed[0]
    if ks.held is not None:
        raise InputError(f"'{ks.held}' is held initially: a scene needs every piece resting", file=problem)
    rng = np.random.default_rng(seed)
    items: dict[str, Item] = {}
    for name in sorted(task.objects, key=_name_key):
        if name == table:
            continue
        kind = _kind_of(task, name)
        if kind is None:
            raise InputError(f"object '{name}' of type '{task.objects[name]}' has no shape "
                             f"(known types: {', '.join(TYPE_KINDS)})", file=problem)
        if kind == "board":
            size: tuple[float, ...] = (_r(0.1 + 0.3 * rng.random()), _r(0.1 + 0.6 * rng.random()),
                                       BOARD_THICKNESS)
        elif kind == "cylinder":
            size = (CYL_RADIUS, CYL_HEIGHT)
        elif kind == "cup":
            size = (CUP_RADIUS, CUP_HEIGHT)
        else:
            size = (BLOCK_SIDE, BLOCK_SIDE, BLOCK_SIDE)
        items[name] = Item(name, kind, size)
    above: dict[str, str] = {}
    bottoms = []
    for name in items:
        sup = ks.supports.get(name, ())
        if len(sup) != 1:
            raise InputError(f"'{name}' rests on {len(sup)} objects initially; the scene builder "
                             "needs exactly one supporter per object", file=problem)
        if sup[0] == table:
            bottoms.append(name)
        elif sup[0] in above:
            raise InputError(f"'{sup[0]}' carries both '{above[sup[0]]}' and '{name}' initially; "
                             "the scene builder handles single stacks only", file=problem)
        else:
            above[sup[0]] = name
    stacks: list[Stack] = []
    for b in bottoms:
        s = [items[b]]
        while s[-1].name in above:
            s.append(items[above[s[-1].name]])
        stacks.append(s)
    if sum(len(s) for s in stacks) != len(items):
        raise InputError("the initial support relation has a cycle or an object not on the table",
                         file=problem)
    poses = layout_stacks(rng, stacks)
    if header is None:
        header = (f"scene of {problem.name} (hand-written problem)\n"
                  f"layout: hybrid generate scene DOMAIN {problem.name} --seed {seed}")
    return scene_text(stacks, poses, header)
