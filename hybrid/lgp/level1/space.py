"""The effective end space X*(a_1:K) of one kinematic structure, as numbers.

Level 1's decision variables are the world-frame planar pose of every placed
(movable) object of the build structure: (x, y) for round objects, (x, y, yaw)
for boxes (a cylinder's yaw changes nothing, and a free direction without cost
only slows Gauss-Newton down). Heights are not variables: an upright object
rests on its supporters' tops, so z follows from contact. Objects with several
supporters need those tops to be equal; a mismatch is found here, structurally,
so level 1 can report the end state infeasible without optimizing; so are the
structures the geometry itself refuses (``refusals``): something resting in a cup
that moves (its body is the closed cylinder), or an object that fits inside a
container's floor at no yaw.

Everything is indexed once per structure (``col[i, k]`` is the variable column of
object ``i``'s coordinate ``k`` in (x, y, yaw), or -1 for a constant), so
objectives can build their terms as numpy index arrays.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from hybrid.lgp.level1.geometry import BOX, Body, Geometry, fits_inside, is_container
from hybrid.symbolic.kinematics import KinematicStructure

HEIGHT_TOL = 1e-4  # m: supporters' tops closer than this count as level


@dataclass
class EndSpace:
    """Index arrays of one structure's end space (built by :func:`build_space`)."""

    names: tuple[str, ...]  # objects in the build structure (supporters first)
    index: dict[str, int]
    code: np.ndarray  # shape code per object (BOX / CYLINDER)
    half: np.ndarray  # (N, 2) footprint half extents (hx, hy); r, r for round objects
    height: np.ndarray  # (N,) full heights
    P0: np.ndarray  # (N, 3) initial positions (constants for non-variables)
    yaw0: np.ndarray  # (N,) initial yaws
    col: np.ndarray  # (N, 3) int: variable column of (x, y, yaw), -1 if constant
    dim: int
    supports: dict[str, tuple[str, ...]]  # restricted to the build structure
    variables: tuple[str, ...]  # objects with variables
    ignored: tuple[str, ...] = ()  # movable objects not in X* (held)
    held: str | None = None  # the held object, movable or not (in the gripper: nowhere in the scene)
    mismatch: list[str] = field(default_factory=list)  # structural height conflicts
    # structures the geometry refuses, as (label, why): 'into a movable container', 'does not fit'
    refusals: list[tuple[str, str]] = field(default_factory=list)
    geometry: Geometry | None = None  # the whole scene's bodies (for objects outside X*)
    depth: tuple[int, ...] = ()  # per object: the paper's h (a root 1, one more than its deepest supporter)

    @property
    def n(self) -> int:
        return len(self.names)

    def pose_arrays(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(P (N,3), yaw (N,)) at decision vector ``x``."""
        P = self.P0.copy()
        yaw = self.yaw0.copy()
        rxy, cxy, ryaw, cyaw = self._scatter
        P[rxy, :2] = x[cxy]
        yaw[ryaw] = x[cyaw]
        return P, yaw

    @cached_property
    def _scatter(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Rows with planar variables and their (x, y) columns; rows with a yaw column."""
        rxy = np.flatnonzero(self.col[:, 0] >= 0)
        ryaw = np.flatnonzero(self.col[:, 2] >= 0)
        return rxy, self.col[rxy, :2], ryaw, self.col[ryaw, 2]

    def to_x(self, P: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """The decision vector holding the variable parts of (P, yaw)."""
        rxy, cxy, ryaw, cyaw = self._scatter
        x = np.zeros(self.dim)
        x[cxy] = P[rxy, :2]
        x[cyaw] = yaw[ryaw]
        return x

    @cached_property
    def sup_index(self) -> tuple[tuple[int, ...], ...]:
        """Per object: its supporters' indices, in ``supports`` order. Like every
        index array here it is derived once: a space is not changed after
        :func:`build_space` (the blocks, starts and checks all read these)."""
        sups: list[tuple[int, ...]] = [()] * self.n
        index = self.index
        for x, ss in self.supports.items():
            sups[index[x]] = tuple([index[s] for s in ss])
        return tuple(sups)

    @cached_property
    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """(supported, supporter) index arrays of every support: supported objects in
        index order, each one's supporters in ``supports`` order."""
        sups = self.sup_index
        child = [z for z, ss in enumerate(sups) for _ in ss]
        sup = [s for ss in sups for s in ss]
        return np.array(child, np.int64), np.array(sup, np.int64)

    @cached_property
    def area(self) -> np.ndarray:
        """Footprint areas (4 hx hy for boxes, pi r^2 for round objects)."""
        return np.where(self.code == BOX, 4.0, np.pi) * self.half[:, 0] * self.half[:, 1]

    # What code outside the blocks reads (the starts, the poses of a result, objectives):
    # named views, so that the index arrays above stay this module's and the blocks' layout.

    def initial_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """(P (N, 3), yaw (N,)): fresh copies of the poses the structure starts from
        (variables at the scene's values, constants where they stay)."""
        return self.P0.copy(), self.yaw0.copy()

    @cached_property
    def container(self) -> np.ndarray:
        """(N,) bool: container floors (bins, fixed cups), which hold what rests on them
        inside (:func:`~hybrid.lgp.level1.geometry.is_container`)."""
        g = self.geometry
        return np.array([g is not None and x in g and is_container(g[x]) for x in self.names], bool)

    @cached_property
    def placed(self) -> np.ndarray:
        """(N,) bool: objects with planar variables (the others are constants)."""
        return self.col[:, 0] >= 0

    @cached_property
    def turning(self) -> np.ndarray:
        """(N,) bool: objects whose yaw is a variable (placed boxes)."""
        return self.col[:, 2] >= 0

    @cached_property
    def is_box(self) -> np.ndarray:
        """(N,) bool: box footprints (the others are round)."""
        return self.code == BOX

    def footprint(self) -> np.ndarray:
        """(N, 2) footprint half extents (hx, hy); r, r for round objects (read only)."""
        return self.half

    def supporters(self, i: int) -> tuple[int, ...]:
        """Indices of object ``i``'s supporters, in ``supports`` order."""
        return self.sup_index[i]

    def base_height(self, i: int) -> float:
        """World height of object ``i``'s underside (from contact)."""
        return float(self.P0[i, 2] - 0.5 * self.height[i])

    def children(self) -> dict[str, tuple[str, ...]]:
        out: dict[str, list[str]] = {}
        for x in self.names:
            for y in self.supports.get(x, ()):
                out.setdefault(y, []).append(x)
        return {k: tuple(v) for k, v in out.items()}


def build_space(structure: KinematicStructure, geometry: Geometry) -> EndSpace:
    """The end space of ``structure``: movable objects (minus the held one) and
    everything they rest on, transitively; other objects are not part of it.

    A held object is not in X*: the end state of a skeleton that ends holding
    something still defines a placement of everything else (its score just does
    not count the held piece). It is listed in ``ignored``.
    """
    held = structure.held
    movable = set(structure.movable) - ({held} if held else set())
    supports_of = structure.supports
    build: set[str] = set()
    stack = sorted(movable)
    while stack:
        x = stack.pop()
        if x in build:
            continue
        build.add(x)
        stack.extend(supports_of.get(x, ()))
    missing = sorted(b for b in build if b not in geometry)
    if missing:
        from hybrid.errors import SceneError

        raise SceneError(f"objects {missing} of the symbolic state have no geometry in the scene")
    depth = _depths(build, supports_of)  # the structure's own recursion is slow on tall towers
    names = tuple(sorted(build, key=lambda x: (depth[x], x)))
    index = {x: i for i, x in enumerate(names)}
    N = len(names)
    bodies = [geometry[x] for x in names]
    code = np.array([b.code for b in bodies], dtype=np.int8)
    half = np.array([(b.hx, b.hy) for b in bodies], float).reshape(N, 2)
    hl = [b.height for b in bodies]
    height = np.array(hl, float)
    pos = [b.position for b in bodies]
    yaw0 = np.array([b.yaw for b in bodies], float)
    supports = {x: tuple(supports_of[x]) for x in names if supports_of.get(x)}
    col = [[-1, -1, -1] for _ in range(N)]
    mismatch: list[str] = []
    refusals: list[tuple[str, str]] = []
    variables: list[str] = []
    z = [float(p[2]) for p in pos]  # contact heights, on Python floats (per object: scalars)
    box = (code == BOX).tolist()
    k = 0
    for i, x in enumerate(names):
        b = bodies[i]
        if x not in movable or b.fixed:
            continue
        variables.append(x)
        ci = col[i]
        ci[0], ci[1] = k, k + 1
        k += 2
        if box[i]:
            ci[2] = k
            k += 1
        sup = supports.get(x)
        if sup:
            inside = [s for s in sup if bodies[index[s]].shape == "cup" and not bodies[index[s]].fixed]
            if inside:  # its body is the closed cylinder (geometry_from_scene): no floor to rest on
                why = f"'{x}' rests in the cup '{inside[0]}', which moves (only a fixed cup holds things in level 1)"
                refusals.append(("into a movable container", why))
            for s in sup:
                f = bodies[index[s]]
                if is_container(f) and not fits_inside(b, f):
                    refusals.append(("does not fit", _misfit(b, f)))
            tops = [z[index[s]] + 0.5 * hl[index[s]] for s in sup]
            if max(tops) - min(tops) > HEIGHT_TOL:
                mismatch.append(
                    f"'{x}' rests on {list(sup)} whose tops differ "
                    f"({', '.join(f'{t:.3f}' for t in tops)} m)"
                )
            z[i] = max(tops) + 0.5 * hl[i]
    P0 = np.array(pos, float).reshape(N, 3)
    P0[:, 2] = z
    col_arr = np.array(col, np.int64).reshape(N, 3)
    ignored = (held,) if held and held in structure.movable else ()
    return EndSpace(
        names=names, index=index, code=code, half=half, height=height, P0=P0, yaw0=yaw0,
        col=col_arr, dim=k, supports=supports, variables=tuple(variables), ignored=ignored, held=held,
        mismatch=mismatch, refusals=refusals, geometry=geometry, depth=tuple(depth[x] for x in names),
    )


def _misfit(obj: Body, floor: Body) -> str:
    """Why ``obj`` cannot rest inside the container floor ``floor``, with the sizes compared."""
    def size(b: Body) -> str:
        return f"{2 * b.hx:.3f} m across" if b.code != BOX else f"{2 * b.hx:.3f} x {2 * b.hy:.3f} m"

    return (f"'{obj.name}' ({size(obj)}) fits at no yaw inside the {floor.shape} '{floor.name}', whose "
            f"floor is {size(floor)} inside its walls, less the clearance kept from them")


def _depths(build: set[str], supports: Mapping[str, tuple[str, ...]]) -> dict[str, int]:
    """Depth of every object of ``build`` (closed under supporters): 1 for a root,
    else one more than its deepest supporter; as
    :attr:`hybrid.symbolic.kinematics.KinematicStructure.depth`, without its
    recursion (an explicit stack)."""
    depth: dict[str, int] = {}
    for root in build:
        if root in depth:
            continue
        path = [root]  # the objects being expanded, each resting on the next
        on_path = {root}
        while path:
            x = path[-1]
            ss = supports.get(x, ())
            for s in ss:
                if s not in depth:
                    if s in on_path:
                        raise ValueError(f"support cycle through '{s}'")
                    path.append(s)
                    on_path.add(s)
                    break
            else:
                path.pop()
                on_path.discard(x)
                depth[x] = 1 + max([depth[s] for s in ss]) if ss else 1
    return depth
