"""A tree of frames with joints; forward kinematics and analytic Jacobians for a
batch of configurations at once.

Every frame has one parent (or the world), a fixed ``origin`` transform in the
parent and a joint that moves it relative to that origin:

=========  ====  ===========================================================
fixed      0
revolute   1     rotation by q about ``axis`` (joint frame)
prismatic  1     translation by q along ``axis``
planar     3     (x, y) translation in the joint frame's xy plane, then yaw
                 about its z: an object resting on a support (paper, sec. 3)
free       6     translation t (3) in the joint frame, then rotation
                 exp([r]) by a rotation vector r (3)
=========  ====  ===========================================================

Why a rotation vector for free joints: it is minimal (no unit-norm constraint
for the optimizer to maintain, unlike a quaternion), smooth and non-singular
for |r| < 2 pi, equal to the angular displacement to first order near r = 0
(a grasp pose starts near its initial guess), and its Jacobian is the closed-form
left Jacobian of SO(3).

Why angular velocity for rotation Jacobians: ``Jang @ dq`` is the world-frame
angular velocity omega, with dR = [omega]x R. It is the geometric Jacobian: it
needs no choice of orientation coordinates, columns of a chain simply add, and
every orientation feature follows from it (d(R v) = -[R v]x Jang dq for an axis
v fixed in the frame; relative rotation errors use R_a^T (Jang_b - Jang_a)).

The FK loop runs over the frames of the tree (topological order), never over the
batch: each step is a few numpy operations on (T, 3, 3) arrays. Frames that no
joint moves (tables, objects at rest) are computed once and broadcast.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from hybrid.errors import SceneError
from hybrid.world.rotations import (
    axis_angle,
    matrix_to_rotvec,
    rot_z,
    rotvec_left_jacobian,
    rotvec_to_matrix,
    skew,
)
from hybrid.world.scene import JOINT_DOFS, ObjectSpec, RobotSpec, Scene, ShapeSpec

if TYPE_CHECKING:  # pragma: no cover
    from hybrid.symbolic.kinematics import KinematicStructure

MANIP = "manip"
_EYE = np.eye(3)


@dataclass(frozen=True, eq=False)
class Frame:
    """One node of the tree; ``q`` columns ``start : start + dofs`` drive its joint."""

    name: str
    parent: str | None  # None = world
    joint: str = "fixed"
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    origin_R: np.ndarray = field(default_factory=lambda: np.eye(3))
    origin_t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    limits: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    home: np.ndarray = field(default_factory=lambda: np.zeros(0))
    shapes: tuple[ShapeSpec, ...] = ()
    kind: str = "robot"  # robot | object | virtual

    @property
    def dofs(self) -> int:
        return JOINT_DOFS[self.joint]


def _free_limits() -> np.ndarray:
    return np.array([[-10.0, 10.0]] * 3 + [[-2 * np.pi, 2 * np.pi]] * 3)


def _planar_limits() -> np.ndarray:
    return np.array([[-10.0, 10.0], [-10.0, 10.0], [-4 * np.pi, 4 * np.pi]])


class FK:
    """Poses (and Jacobians) of all frames for T configurations.

    ``pos`` (T, F, 3), ``rot`` (T, F, 3, 3); ``Jpos`` and ``Jang`` (T, F, 3, n):
    ``Jpos[t, f] @ dq`` is frame f's linear velocity and ``Jang[t, f] @ dq`` its
    world-frame angular velocity. Internally only the frames some joint moves
    carry Jacobian rows (the rest are exactly zero); the full (T, F, 3, n) arrays
    are built on first access, while ``jpos(frame)`` / ``jang(frame)`` and the
    feature helpers below never materialize them.
    """

    def __init__(self, world: "World", pos: np.ndarray, rot: np.ndarray,
                 Jp: np.ndarray | None = None, Ja: np.ndarray | None = None) -> None:
        self.world = world
        self.pos = pos
        self.rot = rot
        self._Jp = Jp  # (T, Fm, 3, n) for world.moving frames
        self._Ja = Ja
        self._full: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def has_jacobians(self) -> bool:
        return self._Jp is not None

    def _materialize(self) -> tuple[np.ndarray, np.ndarray]:
        self._need_jac()
        if self._full is None:
            T, F = self.pos.shape[:2]
            Jpos = np.zeros((T, F, 3, self.world.n))
            Jang = np.zeros((T, F, 3, self.world.n))
            mv = self.world.moving
            rows = slice(mv[0], mv[-1] + 1) if len(mv) and mv[-1] - mv[0] + 1 == len(mv) else mv
            Jpos[:, rows] = self._Jp
            Jang[:, rows] = self._Ja
            self._full = (Jpos, Jang)
        return self._full

    @property
    def Jpos(self) -> np.ndarray | None:
        return self._materialize()[0] if self._Jp is not None else None

    @property
    def Jang(self) -> np.ndarray | None:
        return self._materialize()[1] if self._Jp is not None else None

    def jpos(self, frame: str | int) -> np.ndarray:
        """Position Jacobian (T, 3, n) of one frame."""
        return self._jac(self._Jp, frame)

    def jang(self, frame: str | int) -> np.ndarray:
        """Angular-velocity Jacobian (T, 3, n) of one frame."""
        return self._jac(self._Ja, frame)

    def _jac(self, J: np.ndarray | None, frame: str | int) -> np.ndarray:
        self._need_jac()
        k = self.world.moving_row[self._i(frame)]
        if k < 0:
            return np.zeros((self.pos.shape[0], 3, self.world.n))
        return J[:, k]

    def _i(self, frame: str | int) -> int:
        return frame if isinstance(frame, (int, np.integer)) else self.world.index[frame]

    def position(self, frame: str | int) -> np.ndarray:
        return self.pos[:, self._i(frame)]

    def rotation(self, frame: str | int) -> np.ndarray:
        return self.rot[:, self._i(frame)]

    def point(self, frame: str | int, local: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """World position (T, 3) of a point fixed in ``frame`` (local coordinates
        (3,) or (T, 3)) and its Jacobian (T, 3, n)."""
        i = self._i(frame)
        off = np.einsum("tij,tj->ti", self.rot[:, i], np.broadcast_to(local, (len(self.pos), 3)))
        p = self.pos[:, i] + off
        if not self.has_jacobians:
            return p, None
        return p, self.jpos(i) - skew(off) @ self.jang(i)

    def point_jacobian(self, frame: str | int, p_world: np.ndarray) -> np.ndarray:
        """Jacobian (T, 3, n) of a material point of ``frame`` at world position (T, 3)."""
        i = self._i(frame)
        self._need_jac()
        off = np.asarray(p_world) - self.pos[:, i]
        return self.jpos(i) - skew(off) @ self.jang(i)

    def vector(self, frame: str | int, local: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """A direction fixed in ``frame`` in world coordinates (T, 3) and its Jacobian:
        d(R v) = omega x (R v) = -[R v]x Jang dq."""
        i = self._i(frame)
        v = self.rot[:, i] @ np.asarray(local, dtype=float)
        if not self.has_jacobians:
            return v, None
        return v, -skew(v) @ self.jang(i)

    def relative_position(self, a: str | int, b: str | int) -> tuple[np.ndarray, np.ndarray | None]:
        """Position of frame b expressed in frame a, R_a^T (p_b - p_a), and its
        Jacobian R_a^T (Jpos_b - Jpos_a + [p_b - p_a]x Jang_a)."""
        ia, ib = self._i(a), self._i(b)
        d = self.pos[:, ib] - self.pos[:, ia]
        RaT = np.swapaxes(self.rot[:, ia], -1, -2)
        p = np.einsum("tij,tj->ti", RaT, d)
        if not self.has_jacobians:
            return p, None
        J = self.jpos(ib) - self.jpos(ia) + skew(d) @ self.jang(ia)
        return p, RaT @ J

    def relative_rotation(self, a: str | int, b: str | int) -> tuple[np.ndarray, np.ndarray | None]:
        """R_a^T R_b (T, 3, 3) and the Jacobian (T, 3, n) of the relative angular
        velocity expressed in frame a, R_a^T (Jang_b - Jang_a): d(R_a^T R_b) =
        [R_a^T (w_b - w_a)]x R_a^T R_b."""
        ia, ib = self._i(a), self._i(b)
        RaT = np.swapaxes(self.rot[:, ia], -1, -2)
        Rrel = RaT @ self.rot[:, ib]
        if not self.has_jacobians:
            return Rrel, None
        return Rrel, RaT @ (self.jang(ib) - self.jang(ia))

    def _need_jac(self) -> None:
        if self._Jp is None:
            raise ValueError("FK was computed without Jacobians (jacobians=False)")


@dataclass(frozen=True, eq=False)
class World:
    """An immutable kinematic tree. Kinematic switches return a new World."""

    frames: tuple[Frame, ...]
    # frame pairs never collided with each other (a robot's SRDF disabled pairs)
    disabled: frozenset = frozenset()

    def __post_init__(self) -> None:
        names = [f.name for f in self.frames]
        index = {n: i for i, n in enumerate(names)}
        if len(index) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise SceneError(f"duplicate frame names: {', '.join(dup)}")
        for i, f in enumerate(self.frames):
            if f.parent is not None and (f.parent not in index or index[f.parent] >= i):
                raise ValueError(f"frame '{f.name}': parent '{f.parent}' must come before it")
        object.__setattr__(self, "index", index)
        starts, s = [], 0
        for f in self.frames:
            starts.append(s)
            s += f.dofs
        object.__setattr__(self, "_starts", tuple(starts))
        object.__setattr__(self, "n", s)
        parent_idx = np.array([index[f.parent] if f.parent is not None else -1 for f in self.frames], dtype=int)
        object.__setattr__(self, "parent_idx", parent_idx)
        # ancestor mask: dof j moves frame f iff its joint is on f's path to the root
        F = len(self.frames)
        M = np.zeros((F, s), dtype=bool)
        for i, f in enumerate(self.frames):
            if parent_idx[i] >= 0:
                M[i] = M[parent_idx[i]]
            M[i, starts[i]: starts[i] + f.dofs] = True
        object.__setattr__(self, "ancestor_mask", M)
        object.__setattr__(self, "_static", ~M.any(axis=1))
        moving = np.flatnonzero(M.any(axis=1))
        row = np.full(F, -1, dtype=int)
        row[moving] = np.arange(len(moving))
        object.__setattr__(self, "moving", moving)
        object.__setattr__(self, "moving_row", row)
        rot_dof = np.zeros(s, dtype=bool)
        for f, st in zip(self.frames, starts):
            if f.joint == "revolute":
                rot_dof[st] = True
            elif f.joint == "planar":
                rot_dof[st + 2] = True
            elif f.joint == "free":
                rot_dof[st + 3: st + 6] = True
        object.__setattr__(self, "rot_dof", rot_dof)
        object.__setattr__(self, "_static_poses", self._compute_static())

    # ------------------------------------------------------------------ layout

    index: Mapping[str, int] = field(init=False, repr=False, compare=False)
    n: int = field(init=False, repr=False, compare=False)

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.frames]

    @property
    def joint_slices(self) -> dict[str, slice]:
        """Which columns of q drive which joint (frames with dofs only)."""
        return {f.name: slice(st, st + f.dofs) for f, st in zip(self.frames, self._starts) if f.dofs}

    def frame(self, name: str) -> Frame:
        return self.frames[self.index[name]]

    @property
    def lower(self) -> np.ndarray:
        return np.concatenate([f.limits[:, 0] for f in self.frames if f.dofs] or [np.zeros(0)])

    @property
    def upper(self) -> np.ndarray:
        return np.concatenate([f.limits[:, 1] for f in self.frames if f.dofs] or [np.zeros(0)])

    def home(self) -> np.ndarray:
        return np.concatenate([f.home for f in self.frames if f.dofs] or [np.zeros(0)])

    def subtree(self, name: str) -> list[str]:
        """``name`` and every frame below it."""
        i = self.index[name]
        below = {i}
        for j in range(i + 1, len(self.frames)):
            if self.parent_idx[j] in below:
                below.add(j)
        return [self.frames[j].name for j in sorted(below)]

    # ------------------------------------------------------------------ FK

    def _compute_static(self) -> tuple[np.ndarray, np.ndarray]:
        F = len(self.frames)
        P = np.zeros((F, 3))
        R = np.tile(_EYE, (F, 1, 1))
        for i, f in enumerate(self.frames):
            if not self._static[i]:
                continue
            p = self.parent_idx[i]
            if p < 0:
                R[i], P[i] = f.origin_R, f.origin_t
            else:
                R[i] = R[p] @ f.origin_R
                P[i] = P[p] + R[p] @ f.origin_t
        return P, R

    def fk(self, Q: np.ndarray, jacobians: bool = True) -> FK:
        """Poses of all frames for Q of shape (T, n) (or (n,)), optionally with the
        position and angular Jacobians (T, F, 3, n)."""
        Q = np.asarray(Q, dtype=float)
        if Q.ndim == 1:
            Q = Q[None]
        T, F = Q.shape[0], len(self.frames)
        if Q.shape[1] != self.n:
            raise ValueError(f"configuration has {Q.shape[1]} columns, the world has {self.n} DOFs")
        Ps, Rs = self._static_poses
        P = np.empty((T, F, 3))
        R = np.empty((T, F, 3, 3))
        P[:] = Ps
        R[:] = Rs
        A = np.zeros((T, self.n, 3))  # world axis per dof
        O = np.zeros((T, self.n, 3))  # world point per rotational dof
        for i, f in enumerate(self.frames):
            if self._static[i]:
                continue
            p = self.parent_idx[i]
            if p < 0:
                Rj = np.broadcast_to(f.origin_R, (T, 3, 3))
                pj = np.broadcast_to(f.origin_t, (T, 3))
            else:
                Rp = R[:, p]
                Rj = Rp @ f.origin_R
                pj = P[:, p] + Rp @ f.origin_t
            st = self._starts[i]
            j = f.joint
            if j == "fixed":
                R[:, i], P[:, i] = Rj, pj
            elif j == "revolute":
                R[:, i] = Rj @ axis_angle(f.axis, Q[:, st])
                P[:, i] = pj
                A[:, st] = Rj @ f.axis
                O[:, st] = pj
            elif j == "prismatic":
                a = Rj @ f.axis
                R[:, i] = Rj
                P[:, i] = pj + a * Q[:, st, None]
                A[:, st] = a
            elif j == "planar":
                ex, ey, ez = Rj[..., 0], Rj[..., 1], Rj[..., 2]
                pos = pj + ex * Q[:, st, None] + ey * Q[:, st + 1, None]
                R[:, i] = Rj @ rot_z(Q[:, st + 2])
                P[:, i] = pos
                A[:, st], A[:, st + 1], A[:, st + 2] = ex, ey, ez
                O[:, st + 2] = pos
            elif j == "free":
                t, r = Q[:, st: st + 3], Q[:, st + 3: st + 6]
                pos = pj + np.einsum("tij,tj->ti", Rj, t)
                R[:, i] = Rj @ rotvec_to_matrix(r)
                P[:, i] = pos
                A[:, st: st + 3] = np.swapaxes(Rj, -1, -2)
                A[:, st + 3: st + 6] = np.swapaxes(Rj @ rotvec_left_jacobian(r), -1, -2)
                O[:, st + 3: st + 6] = pos[:, None]
            else:  # pragma: no cover - validated at construction
                raise ValueError(f"unknown joint type {j}")
        if not jacobians:
            return FK(self, P, R)
        Jp, Ja = self._jacobians(P, A, O)
        return FK(self, P, R, Jp, Ja)

    def _jacobians(self, P: np.ndarray, A: np.ndarray, O: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows for the moving frames: a rotational dof j with world axis a_j through
        o_j gives a_j x (p_f - o_j) (position) and a_j (angular); a translational
        one gives a_j and 0; masked by whether j is an ancestor of f."""
        T, n = P.shape[0], self.n
        moving = self.moving
        if n == 0 or len(moving) == 0:
            return np.zeros((T, 0, 3, n)), np.zeros((T, 0, 3, n))
        M = self.ancestor_mask[moving]  # (Fm, n)
        rot = self.rot_dof
        At = np.swapaxes(A, 1, 2)  # (T, 3, n)
        Ot = np.swapaxes(O, 1, 2)
        r = P[:, moving, :, None] - Ot[:, None]  # (T, Fm, 3, n)
        ax, ay, az = At[:, None, 0], At[:, None, 1], At[:, None, 2]
        rx, ry, rz = r[:, :, 0], r[:, :, 1], r[:, :, 2]
        Jp = np.empty_like(r)
        np.multiply(ay, rz, out=Jp[:, :, 0]); Jp[:, :, 0] -= az * ry
        np.multiply(az, rx, out=Jp[:, :, 1]); Jp[:, :, 1] -= ax * rz
        np.multiply(ax, ry, out=Jp[:, :, 2]); Jp[:, :, 2] -= ay * rx
        if (~rot).any():
            Jp[..., ~rot] = At[:, None][..., ~rot]
        Jp *= M[None, :, None, :]
        Ja = At[:, None] * (M & rot)[None, :, None, :]
        return Jp, Ja

    # ------------------------------------------------------------------ building

    @staticmethod
    def from_robot(robot: RobotSpec, manipulation_frame: bool = True) -> "World":
        frames = [
            Frame(j.name, None if j.parent == "world" else j.parent, j.type, j.axis, j.origin.R, j.origin.t,
                  j.limits, j.home, j.shapes, "robot")
            for j in robot.joints
        ]
        if manipulation_frame:
            frames.append(Frame(MANIP, robot.gripper, "free", limits=_free_limits(), home=np.zeros(6), kind="virtual"))
        return World(tuple(frames), getattr(robot, "disabled_pairs", frozenset()))

    @staticmethod
    def from_scene(scene: Scene, manipulation_frame: bool = True, robot: bool = True) -> "World":
        """Robot (+ the free manipulation frame under the gripper) and every scene
        object as a fixed child of the world at its initial pose."""
        base = World.from_robot(scene.robot, manipulation_frame) if robot else World(())
        clash = sorted(set(scene.objects) & (set(base.index) | {"world"}))
        if clash:
            raise SceneError(f"object name(s) clash with robot frames: {', '.join(clash)}",
                             file=scene.path, field=f"objects.{clash[0]}")
        objs = [object_frame(o) for o in scene.objects.values()]
        return World(base.frames + tuple(objs), base.disabled)

    @property
    def gripper(self) -> str | None:
        if MANIP in self.index:
            return self.frame(MANIP).parent
        return None

    def add_frame(self, frame: Frame) -> "World":
        return World(self.frames + (frame,), self.disabled)

    def q_map(self, other: "World", q_other: np.ndarray, fill: np.ndarray | None = None) -> np.ndarray:
        """Carry configuration(s) of ``other`` over to this world, joint by joint (same
        name and type); other columns come from ``fill`` (default: home)."""
        q_other = np.asarray(q_other, dtype=float)
        out = np.array(fill if fill is not None else self.home(), dtype=float)
        if q_other.ndim == 2:
            out = np.tile(out, (q_other.shape[0], 1))
        sl_new, sl_old = self.joint_slices, other.joint_slices
        for name, s in sl_new.items():
            if name in sl_old and other.frame(name).joint == self.frame(name).joint:
                out[..., s] = q_other[..., sl_old[name]]
        return out

    def reparent(self, name: str, new_parent: str | None, q: np.ndarray, joint: str = "fixed") -> tuple["World", np.ndarray]:
        """Kinematic switch: attach frame ``name`` (with its subtree) to ``new_parent``
        through a ``fixed``, ``free`` or ``planar`` joint, keeping every world pose
        at configuration ``q``. Returns the new world and q mapped into it.

        Grasp = reparent(obj, "manip" or the gripper, q, "fixed" or "free"); place
        = reparent(obj, supporter, q, "planar" if it stays movable else "fixed").
        """
        if joint not in ("fixed", "free", "planar"):
            raise ValueError(f"reparent joint must be fixed, free or planar, got {joint}")
        q = np.asarray(q, dtype=float)
        if new_parent is not None and new_parent in self.subtree(name):
            raise ValueError(f"cannot attach '{name}' below itself ('{new_parent}')")
        fk = self.fk(q, jacobians=False)
        i = self.index[name]
        Rf, pf = fk.rot[0, i], fk.pos[0, i]
        if new_parent is None:
            Rn, pn = _EYE, np.zeros(3)
        else:
            Rn, pn = fk.rot[0, self.index[new_parent]], fk.pos[0, self.index[new_parent]]
        R_rel = Rn.T @ Rf
        t_rel = Rn.T @ (pf - pn)
        old = self.frames[i]
        if joint == "fixed":
            new = replace(old, parent=new_parent, joint="fixed", origin_R=R_rel, origin_t=t_rel,
                          limits=np.zeros((0, 2)), home=np.zeros(0))
            qj = np.zeros(0)
        elif joint == "free":
            qj = np.concatenate([t_rel, matrix_to_rotvec(R_rel)])
            new = replace(old, parent=new_parent, joint="free", origin_R=_EYE, origin_t=np.zeros(3),
                          limits=_free_limits(), home=qj)
        else:
            yaw = float(np.arctan2(R_rel[1, 0], R_rel[0, 0]))
            Ro = R_rel @ rot_z(-yaw)
            # planar x, y in the origin's xy plane: split t_rel into plane and normal parts
            ez = Ro[:, 2]
            h = float(ez @ t_rel)
            qxy = Ro.T @ (t_rel - h * ez)
            qj = np.array([qxy[0], qxy[1], yaw])
            new = replace(old, parent=new_parent, joint="planar", origin_R=Ro, origin_t=h * ez,
                          limits=_planar_limits(), home=qj)
        frames = list(self.frames)
        frames[i] = new
        world = World(tuple(_toposort(frames)), self.disabled)
        fill = world.home()
        fill_world = world.q_map(self, q, fill)
        # the re-parented joint's values are the new ones even if name/type match
        if new.dofs:
            fill_world[world.joint_slices[name]] = qj
        return world, fill_world

    def with_structure(self, ks: "KinematicStructure", q: np.ndarray) -> tuple["World", np.ndarray]:
        """The kinematics of a symbolic state (paper: state symbols define kinematics):
        each supported object becomes a child of its first supporter (planar if it is
        movable, else fixed), the held object a fixed child of the manipulation frame
        (or the gripper). Poses at ``q`` are kept."""
        world, q = self, np.asarray(q, dtype=float)
        for x in ks.order:
            if x not in world.index:
                continue
            sup = ks.supporters(x)
            if sup:
                world, q = world.reparent(x, sup[0], q, "planar" if x in ks.movable else "fixed")
        if ks.held is not None and ks.held in world.index:
            hand = MANIP if MANIP in world.index else self.gripper
            if hand is None:
                raise ValueError("the world has no manipulation frame or gripper to hold objects")
            world, q = world.reparent(ks.held, hand, q, "fixed")
        return world, q


def object_frame(o: ObjectSpec, parent: str | None = None) -> Frame:
    """A scene object as a fixed frame at its pose (centre of its shape)."""
    return Frame(o.name, parent, "fixed", origin_R=o.rotation, origin_t=np.array(o.position, dtype=float),
                 shapes=o.parts(), kind="object")


def _toposort(frames: Sequence[Frame]) -> list[Frame]:
    """Stable topological order (parents first), keeping the given order otherwise."""
    names = {f.name for f in frames}
    done: set[str] = set()
    out: list[Frame] = []
    pending = list(frames)
    while pending:
        rest = []
        for f in pending:
            if f.parent is None or f.parent in done or f.parent not in names:
                out.append(f)
                done.add(f.name)
            else:
                rest.append(f)
        if len(rest) == len(pending):
            raise ValueError("cycle in the frame tree: " + ", ".join(f.name for f in rest))
        pending = rest
    return out
