"""Random tower instances (PDDL problem + scene), after the paper's 2015 code.

Distribution: ``10 + rnd(20)`` objects unless N is given; each a cylinder
(radius 0.05 m, height 0.2 m) with probability 0.6, else a board of
(0.1 + 0.3U) x (0.1 + 0.6U) x 0.02 m. With ``blocks = f`` an object is first a
block (a cube of side 0.08, 0.1 or 0.12 m) with probability f, and the
cylinder/board draw applies to the rest, so ``f = 0`` is exactly the paper's
distribution. All pieces start on the side table (1.7 x 2.5 m), laid out without
overlap by rejection sampling of oriented footprints; the target table is
1 x 1 m at (0.6, 0, 0.6).

Heights: 0.6 m is the TOP surface of both tables (they are 0.04 m slabs with
centre z = 0.58): the paper gives the table position, and taking it as the
working surface keeps every resting height a round number (a cylinder centre at
0.7, a board at 0.61).

Determinism: one ``numpy.random.default_rng(seed)`` stream in a fixed draw
order, numbers printed with a fixed format, so the same arguments give
byte-identical files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from hybrid.errors import InputError

TABLE_TOP = 0.6
TABLE_THICKNESS = 0.04
SIDE_SIZE = (1.7, 2.5)
SIDE_CENTER = (-1.15, 0.0)
TARGET_SIZE = (1.0, 1.0)
TARGET_CENTER = (0.6, 0.0)
CYL_RADIUS, CYL_HEIGHT = 0.05, 0.2
BOARD_THICKNESS = 0.02
BLOCK_SIDES = (0.08, 0.1, 0.12)
GAP = 0.03  # free space kept between footprints and to the table edge
MAX_TRIES = 4000
MAX_OBJECTS = 1000

COLORS = {
    "table": (0.55, 0.45, 0.35),
    "cylinder": (0.85, 0.55, 0.2),
    "board": (0.65, 0.5, 0.3),
    "block": (0.3, 0.5, 0.8),
}


@dataclass(frozen=True)
class Piece:
    name: str
    kind: str  # cylinder | board | block
    size: tuple[float, ...]  # box: full sizes; cylinder: (radius, height)

    @property
    def shape(self) -> str:
        return "cylinder" if self.kind == "cylinder" else "box"

    @property
    def height(self) -> float:
        return self.size[1] if self.kind == "cylinder" else self.size[2]

    def half_xy(self) -> tuple[float, float]:
        if self.kind == "cylinder":
            return (self.size[0], self.size[0])
        return (self.size[0] / 2, self.size[1] / 2)


def _r(v: float) -> float:
    """Round to 0.1 mm, the precision written to the files."""
    return round(float(v), 4)


def draw_pieces(rng: np.random.Generator, n: int | None, blocks: float = 0.0) -> list[Piece]:
    """The paper's random assortment (plus blocks with probability ``blocks``)."""
    if n is None:
        n = 10 + int(rng.integers(20))
    kinds: list[tuple[str, tuple[float, ...]]] = []
    for _ in range(n):
        u = float(rng.random())
        if u < blocks:
            side = BLOCK_SIDES[int(rng.integers(len(BLOCK_SIDES)))]
            kinds.append(("block", (side, side, side)))
            continue
        v = (u - blocks) / (1.0 - blocks) if blocks > 0 else u
        if v < 0.6:
            kinds.append(("cylinder", (CYL_RADIUS, CYL_HEIGHT)))
        else:
            sx = _r(0.1 + 0.3 * rng.random())
            sy = _r(0.1 + 0.6 * rng.random())
            kinds.append(("board", (sx, sy, BOARD_THICKNESS)))
    counters = {"cylinder": 0, "board": 0, "block": 0}
    prefix = {"cylinder": "c", "board": "b", "block": "k"}
    pieces = []
    for kind, size in kinds:
        counters[kind] += 1
        pieces.append(Piece(f"{prefix[kind]}{counters[kind]}", kind, size))
    return pieces


def _corners(x: float, y: float, yaw: float, hx: float, hy: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    return local @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def _separated(a: np.ndarray, b: np.ndarray, gap: float) -> bool:
    """2D separating-axis test for two convex quads, with a required gap."""
    for poly in (a, b):
        for i in range(4):
            e = poly[(i + 1) % 4] - poly[i]
            axis = np.array([-e[1], e[0]]) / math.hypot(*e)
            pa, pb = a @ axis, b @ axis
            if pa.max() + gap <= pb.min() or pb.max() + gap <= pa.min():
                return True
    return False


def layout(rng: np.random.Generator, pieces: list[Piece]) -> list[tuple[float, float, float]]:
    """Non-overlapping (x, y, yaw) on the side table.

    Random first (large footprints placed first, uniform position and yaw, as the
    paper's scattered initial scenes); when some piece finds no free spot, the
    whole set is packed on shelves instead (deterministic, axis-aligned), which
    fits about twice as many pieces as random placement does.
    """
    need = sum((2 * p.half_xy()[0] + GAP) * (2 * p.half_xy()[1] + GAP) for p in pieces)
    poses = _random_layout(rng, pieces) if need <= SIDE_SIZE[0] * SIDE_SIZE[1] else None
    if poses is None:
        poses = _shelf_layout(pieces)
    if poses is None:
        raise InputError(
            f"cannot lay out {len(pieces)} pieces on the {SIDE_SIZE[0]} x {SIDE_SIZE[1]} m side table "
            "without overlap; use fewer objects",
            field="--objects",
        )
    return poses


def scatter(rng: np.random.Generator, halves: Sequence[tuple[float, float]], round_: Sequence[bool],
            center: tuple[float, float], size: tuple[float, float],
            placed: Sequence[np.ndarray] = ()) -> list[tuple[float, float, float]] | None:
    """Random non-overlapping (x, y, yaw) for footprints of half extents ``halves``
    on a ``size`` table at ``center``, largest first, at least GAP apart from each
    other and from the already ``placed`` corner quads; round footprints keep
    yaw 0. None when one finds no spot in MAX_TRIES draws. Shared by every
    generator so that the paper's scattered layout is drawn one way only."""
    cx, cy = center
    ex, ey = size[0] / 2 - GAP, size[1] / 2 - GAP
    order = sorted(range(len(halves)), key=lambda i: -(halves[i][0] * halves[i][1]))
    quads = list(placed)
    poses: dict[int, tuple[float, float, float]] = {}
    for i in order:
        hx, hy = halves[i]
        for _ in range(MAX_TRIES):
            yaw = 0.0 if round_[i] else _r(rng.uniform(-math.pi, math.pi))
            x = _r(rng.uniform(cx - ex, cx + ex))
            y = _r(rng.uniform(cy - ey, cy + ey))
            quad = _corners(x, y, yaw, hx, hy)
            if (np.abs(quad[:, 0] - cx) > ex).any() or (np.abs(quad[:, 1] - cy) > ey).any():
                continue
            if all(_separated(quad, q, GAP) for q in quads):
                quads.append(quad)
                poses[i] = (x, y, yaw)
                break
        else:
            return None
    return [poses[i] for i in range(len(halves))]


def _random_layout(rng: np.random.Generator, pieces: list[Piece]) -> list[tuple[float, float, float]] | None:
    return scatter(rng, [p.half_xy() for p in pieces], [p.kind == "cylinder" for p in pieces],
                   SIDE_CENTER, SIDE_SIZE)


def _shelf_layout(pieces: list[Piece]) -> list[tuple[float, float, float]] | None:
    """Next-fit decreasing shelves: pieces sorted by their short side, shelves of
    decreasing depth stacked across the table, pieces side by side along each
    shelf, each turned to take the least shelf length that fits the shelf depth.
    Shelves are tried along both table axes."""
    for across in (0, 1):
        poses = _shelves(pieces, across)
        if poses is not None:
            return poses
    return None


def _shelves(pieces: list[Piece], across: int) -> list[tuple[float, float, float]] | None:
    c = SIDE_CENTER
    lo = [c[k] - SIDE_SIZE[k] / 2 + GAP for k in (0, 1)]
    hi = [c[k] + SIDE_SIZE[k] / 2 - GAP for k in (0, 1)]
    along = 1 - across
    sides = [sorted((2 * p.half_xy()[0], 2 * p.half_xy()[1])) for p in pieces]
    order = sorted(range(len(pieces)), key=lambda i: (-sides[i][0], -sides[i][1], pieces[i].name))
    poses: dict[int, tuple[float, float, float]] = {}
    s0, depth, t = lo[across], 0.0, lo[along]
    for i in order:
        short, long_ = sides[i]
        for attempt in (0, 1):
            if depth == 0.0:
                depth = short
            # lie long side across the shelf when it fits the depth, else along it
            use = (short, long_) if long_ > depth + 1e-12 else (long_, short)
            d_across, d_along = use
            if t + d_along <= hi[along] + 1e-12 and s0 + d_across <= hi[across] + 1e-12:
                break
            if attempt == 1:
                return None
            s0, depth, t = s0 + depth + GAP, 0.0, lo[along]
        centre = [0.0, 0.0]
        centre[across] = s0 + d_across / 2
        centre[along] = t + d_along / 2
        hx, hy = pieces[i].half_xy()
        ext_x = d_across if across == 0 else d_along
        yaw = 0.0 if abs(2 * hx - ext_x) < 1e-12 else math.pi / 2
        poses[i] = (_r(centre[0]), _r(centre[1]), _r(yaw))
        t += d_along + GAP
    return [poses[i] for i in range(len(pieces))]


def _fmt(v: float) -> str:
    s = f"{v:.4f}".rstrip("0")
    if s.endswith("."):
        s += "0"
    return "0.0" if s in ("-0.0", "") else s


def _vec(v) -> str:
    return "[" + ", ".join(_fmt(x) for x in v) + "]"


def scene_text(pieces: list[Piece], poses: list[tuple[float, float, float]], header: str) -> str:
    """The scene YAML, written by hand so the layout and number format are fixed."""
    lines = [f"# {line}" for line in header.splitlines()]
    lines += [
        "# Conventions: position = shape centre, box size = full (sx, sy, sz),",
        "# cylinder size = (radius, height), yaw about world z. Table tops at z = 0.6.",
        "robot: default",
        "objects:",
    ]
    zc = TABLE_TOP - TABLE_THICKNESS / 2
    for name, (x, y), (sx, sy) in (("side", SIDE_CENTER, SIDE_SIZE), ("target", TARGET_CENTER, TARGET_SIZE)):
        lines.append(
            f"  {name}: {{shape: box, size: {_vec((sx, sy, TABLE_THICKNESS))}, "
            f"position: {_vec((x, y, zc))}, fixed: true, color: {_vec(COLORS['table'])}}}"
        )
    for p, (x, y, yaw) in zip(pieces, poses):
        z = TABLE_TOP + p.height / 2
        lines.append(
            f"  {p.name}: {{shape: {p.shape}, size: {_vec(p.size)}, position: {_vec((x, y, z))}, "
            f"yaw: {_fmt(yaw)}, color: {_vec(COLORS[p.kind])}}}"
        )
    return "\n".join(lines) + "\n"


def _wrap(items: list[str], indent: str, width: int = 88) -> list[str]:
    out, cur = [], ""
    for it in items:
        if cur and len(indent) + len(cur) + 1 + len(it) > width:
            out.append(indent + cur)
            cur = it
        else:
            cur = f"{cur} {it}" if cur else it
    if cur:
        out.append(indent + cur)
    return out


def pddl_text(name: str, pieces: list[Piece], header: str) -> str:
    """The problem for pddl/tower/domain.pddl: everything on `side`, build on `target`."""
    by = {k: [p.name for p in pieces if p.kind == k] for k in ("cylinder", "board", "block")}
    posts = by["cylinder"] + by["block"]
    lines = [f"; {line}" for line in header.splitlines()]
    lines += [f"(define (problem {name})", "  (:domain tower)", "  (:objects side target - table"]
    for kind in ("cylinder", "board", "block"):
        if by[kind]:
            lines += _wrap(by[kind] + [f"- {kind}"], " " * 12)
    lines[-1] += ")"
    facts = ["(handempty)", "(build-on target)"] + [f"(on {p.name} side)" for p in pieces]
    facts += [f"(lt {p} {q})" for i, p in enumerate(posts) for q in posts[i + 1:]]
    body = _wrap(facts, " " * 9)
    body[0] = "  (:init " + body[0].lstrip()
    body[-1] += ")"
    lines += body
    lines += ["  ; the objective is on the final geometry; symbolically only an empty hand",
              "  (:goal (handempty))", ")"]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class TowerInstance:
    name: str
    pddl: str
    scene: str
    pieces: tuple[Piece, ...]


def generate_tower(n: int | None, seed: int, blocks: float = 0.0) -> TowerInstance:
    """A random instance; ``name`` is ``tower-<N>-s<seed>`` with the drawn N."""
    if n is not None and not 1 <= n <= MAX_OBJECTS:
        raise InputError(f"--objects must be between 1 and {MAX_OBJECTS}, got {n}", field="--objects")
    if not 0.0 <= blocks < 1.0 or math.isnan(blocks):
        raise InputError(f"--blocks is a probability in [0, 1), got {blocks}", field="--blocks")
    if seed < 0:
        raise InputError(f"--seed must be non-negative, got {seed}", field="--seed")
    rng = np.random.default_rng(seed)
    pieces = draw_pieces(rng, n, blocks)
    poses = layout(rng, pieces)
    kind_order = {"cylinder": 0, "board": 1, "block": 2}
    order = sorted(range(len(pieces)), key=lambda i: (kind_order[pieces[i].kind], int(pieces[i].name[1:])))
    pieces, poses = [pieces[i] for i in order], [poses[i] for i in order]
    name = f"tower-{len(pieces)}-s{seed}"
    args = f"--objects {n} " if n is not None else ""
    args += f"--seed {seed}" + (f" --blocks {blocks:g}" if blocks > 0 else "")
    header = f"generated by: hybrid generate tower {args}\ninstance {name} for pddl/tower/domain.pddl"
    return TowerInstance(name, pddl_text(name, pieces, header), scene_text(pieces, poses, header), tuple(pieces))


def scene_for_pieces(pieces: list[Piece], seed: int, header: str) -> str:
    """A scene for a hand-written problem (e.g. tower-3): given pieces, random layout."""
    return scene_text(pieces, layout(np.random.default_rng(seed), pieces), header)
