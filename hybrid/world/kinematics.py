"""The one kinematic model: a tree of frames with joints; forward kinematics and
analytic Jacobians for a batch of configurations at once.

Collision queries (:mod:`hybrid.world.collision`), KOMO's features and collision
slots (:mod:`hybrid.komo`, through :class:`Chain`) and the path validator
(:mod:`hybrid.validation_robot`) all compute poses with :meth:`Chain.fk` here:
a :class:`World` compiles its frames into a :class:`Chain`, and KOMO's chain is
the :class:`World` of the robot (plus the manipulation frame) compiled the same
way. Trees, not only chains: every frame names its parent, so two arms on one
base (or two robots) are one tree whose Jacobian columns do not mix.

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

Why geometric Jacobians: ``Jang @ dq`` is the world-frame angular velocity
omega, with dR = [omega]x R. It needs no choice of orientation coordinates,
columns of a tree simply add, and every orientation feature follows from it
(d(R v) = -[R v]x Jang dq for an axis v fixed in the frame; relative rotation
errors use R_a^T (Jang_b - Jang_a)). One FK pass records, per DOF, its world
axis, a world point on it and whether it rotates or translates; then the
position Jacobian of any point p of frame f is axis_c x (p - anchor_c)
(rotational) or axis_c (translational), masked by whether DOF c is an ancestor
of f. Nothing per frame is stored that a feature does not ask for.

The FK loop runs over the frames of the tree (topological order), never over the
batch: each step is a few numpy operations on (T, 3, 3) arrays. Frames that no
joint moves (tables, objects at rest, a table-mounted arm's base) are computed
once and broadcast.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from hybrid.errors import SceneError
from hybrid.world.rotations import matrix_to_rotvec, rot_z, sinc_terms, skew
from hybrid.world.scene import JOINT_DOFS, ObjectSpec, RobotSpec, Scene, ShapeSpec

if TYPE_CHECKING:  # pragma: no cover
    from hybrid.symbolic.kinematics import KinematicStructure

MANIP = "manip"  # the virtual 6-DoF manipulation frame under the gripper (paper sec. 4.2)
_EYE = np.eye(3)
_EYE.flags.writeable = False


# ----------------------------------------------------------------------------- the FK


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (length 3), broadcast. numpy's ``np.cross`` spends
    ~50 us per call in axis bookkeeping on the small arrays KOMO uses; this is ~5x less."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def skew_neg_matmul(p: np.ndarray, A: np.ndarray) -> np.ndarray:
    """-[p]x @ A for p (B, 3) and A (B, 3, n), i.e. the columns of A crossed with p (a_c x p).
    (A batched matmul with the skew matrices: measured 2x faster than writing the rows out.)"""
    return skew(-p) @ A


@dataclass(frozen=True)
class ChainJoint:
    """One frame of a compiled tree: its joint, parent index and first column in x."""

    name: str
    type: str  # fixed | revolute | prismatic | planar | free
    parent: int  # index of the parent frame, -1 = world
    axis: np.ndarray
    R0: np.ndarray
    t0: np.ndarray
    offset: int  # first column in x
    dofs: int


@dataclass
class KinState:
    """FK of a batch: frame rotations R (B, F, 3, 3), positions p (B, F, 3), DOF motion data.

    Jacobians come from two per-FK arrays in (B, 3, n) layout, so that a feature's
    point Jacobian is one cross product and one mask, not a cross per DOF:
    ``axr`` = the axis of each rotational DOF (0 for translational ones) and
    ``lin0`` = anchor x axis for rotational DOFs, the axis for translational ones.
    Then d p / d x_c = axis_c x (p - anchor_c) = axis_c x p + lin0_c (rotational)
    and axis_c (translational), for any point p.
    """

    R: np.ndarray
    p: np.ndarray
    axes: np.ndarray  # (B, n, 3) world direction of each DOF
    anchors: np.ndarray  # (B, n, 3) a point on each rotational DOF's axis
    rot: np.ndarray  # (n,) bool
    anc: np.ndarray  # (F, n) bool: DOF c moves frame f
    axr: np.ndarray | None = None  # (B, 3, n)
    lin0: np.ndarray | None = None  # (B, 3, n)

    def __post_init__(self) -> None:
        if self.axr is None:
            axT = np.swapaxes(self.axes, 1, 2)
            # (B, 3, n) views in the (B, n, 3) layout of the FK pass. Kept so (not made
            # contiguous): KOMO's stacked products over them pick their kernel by layout, and
            # a different kernel rounds differently in the last bit, which KOMO's iterates follow
            self.axr = axT * self.rot
            self.lin0 = np.where(self.rot, np.swapaxes(cross(self.anchors, self.axes), 1, 2), axT)

    def take(self, rows: np.ndarray | slice) -> KinState:
        """The FK of a subset of the batch (slices of a trajectory; a slice gives views)."""
        if isinstance(rows, slice) and rows == slice(None):
            return self
        assert self.axr is not None and self.lin0 is not None
        return KinState(self.R[rows], self.p[rows], self.axes[rows], self.anchors[rows], self.rot, self.anc,
                        self.axr[rows], self.lin0[rows])

    def point_jac(self, b: np.ndarray | slice, f: np.ndarray | int, points: np.ndarray) -> np.ndarray:
        """d points / dx for points (M, 3) rigidly attached to frame(s) f at batch rows b -> (M, 3, n)."""
        assert self.axr is not None and self.lin0 is not None
        axr, lin0 = (self.axr, self.lin0) if isinstance(b, slice) else (self.axr[b], self.lin0[b])
        J = skew_neg_matmul(points, axr)
        J += lin0
        mask = self.anc[f]  # (n,) or (M, n)
        J *= mask[:, None, :] if mask.ndim == 2 else mask
        return J

    def pos_jac(self, f: np.ndarray | int, points: np.ndarray) -> np.ndarray:
        """d points / dx, points (B, 3) rigidly attached to frame(s) f -> (B, 3, n)."""
        return self.point_jac(slice(None), f, points)

    def ang_jac(self, f: np.ndarray | int, b: np.ndarray | slice | None = None) -> np.ndarray:
        """Angular velocity Jacobian of frame(s) f (at batch rows b) -> (B, 3, n)."""
        assert self.axr is not None
        axr = self.axr if b is None else self.axr[b]
        mask = self.anc[f]
        return axr * (mask[:, None, :] if mask.ndim == 2 else mask)

    def frame_jacobians(self, frames: np.ndarray | slice) -> tuple[np.ndarray, np.ndarray]:
        """Position and angular Jacobians (B, Fm, 3, n) of the origins of ``frames``
        at once. Why one matmul: a_c x p_f + lin0_c is linear in (p_f, 1), so row k
        of every frame's Jacobian is [p_f, 1] @ C_k with C_k (4, n) built from the
        axes and lin0: one batched (Fm, 4) @ (4, 3n) product per configuration
        instead of a dozen broadcast passes (measured ~3x faster for the Panda at
        T = 1000), then the ancestry mask."""
        assert self.axr is not None and self.lin0 is not None
        B, n = self.p.shape[0], self.axr.shape[2]
        P = self.p[:, frames]
        Fm = P.shape[1]
        a = np.ascontiguousarray(self.axr)  # a strided one makes the broadcast below ~3x slower
        P1 = np.empty((B, Fm, 4))
        P1[:, :, :3] = P
        P1[:, :, 3] = 1.0
        C = np.zeros((B, 4, 3, n))
        # rows of a x p: (ay pz - az py, az px - ax pz, ax py - ay px)
        C[:, 2, 0], C[:, 1, 0] = a[:, 1], -a[:, 2]
        C[:, 0, 1], C[:, 2, 1] = a[:, 2], -a[:, 0]
        C[:, 1, 2], C[:, 0, 2] = a[:, 0], -a[:, 1]
        C[:, 3] = self.lin0
        Jp = np.matmul(P1, C.reshape(B, 4, 3 * n)).reshape(B, Fm, 3, n)
        mask = self.anc[frames].astype(float)[None, :, None, :]
        Jp *= mask
        Ja = a[:, None] * mask
        return Jp, Ja


class Chain:
    """A compiled kinematic tree (one frame per joint, topological order) and its FK.

    The robot's view for KOMO (:meth:`from_robot`: limits, home, gripper, link
    shapes, grasp contact) and the compiled form of every :class:`World`
    (:attr:`World.tree`) are this one class, so there is one FK.
    """

    def __init__(self, joints: list[ChainJoint], names: list[str], shapes: dict[str, list] | None = None,
                 limits: np.ndarray | None = None, home: np.ndarray | None = None, gripper: str = "",
                 contact_frames: tuple[str, ...] = ()):
        self.joints = joints
        self.names = names
        self.index = {n: i for i, n in enumerate(names)}
        self.n = sum(j.dofs for j in joints)
        self.shapes = shapes or {}
        self.limits = limits if limits is not None else np.tile([[-np.inf, np.inf]], (self.n, 1))
        self.home = home if home is not None else np.zeros(self.n)
        self.gripper = gripper
        self.disabled_pairs: frozenset = frozenset()  # link pairs never collided (an SRDF's)
        self.grasp_depth = 0.0  # m of the gripper frame below the top face in a grasp
        self.grasp_width: float | None = None  # m between open fingers closing along y; None: a pad
        self.contact_frames = tuple(contact_frames) or ((gripper,) if gripper else ())
        self.world: World | None = None  # the World this chain was compiled from, if any
        anc = np.zeros((len(joints), self.n), dtype=bool)
        rot = np.zeros(self.n, dtype=bool)
        for i, j in enumerate(joints):
            if j.parent >= 0:
                anc[i] = anc[j.parent]
            anc[i, j.offset: j.offset + j.dofs] = True
            if j.type == "revolute":
                rot[j.offset] = True
            elif j.type == "planar":
                rot[j.offset + 2] = True
            elif j.type == "free":
                rot[j.offset + 3: j.offset + 6] = True
        self.anc, self.rot = anc, rot
        static = ~anc.any(axis=1)
        self.static = np.flatnonzero(static)  # frames no joint moves: computed once
        self.moving = np.flatnonzero(~static)
        self._consts: list[tuple] | None = None
        self._static_poses: tuple[np.ndarray, np.ndarray] | None = None

    @staticmethod
    def from_robot(spec: RobotSpec, manipulation_frame: bool = True) -> Chain:
        """From a :class:`hybrid.world.RobotSpec`; appends the free manipulation frame under the
        gripper. The tree is that of ``World.from_robot``; the manipulation frame is unbounded here
        (KOMO's grasp equalities place it, no box limit should)."""
        world = World.from_robot(spec, manipulation_frame)
        lims, home = [], []
        for f in world.frames:
            if f.dofs:
                lims.append(np.tile([[-np.inf, np.inf]], (6, 1)) if f.name == MANIP and f.kind == "virtual"
                            else np.asarray(f.limits, float).reshape(-1, 2))
                home.append(np.asarray(f.home, float).ravel())
        t = world.tree
        chain = Chain(t.joints, t.names, {f.name: list(f.shapes) for f in world.frames},
                      np.concatenate(lims) if lims else None, np.concatenate(home) if home else None,
                      spec.gripper, tuple(getattr(spec, "contact_frames", ()) or ()))
        chain.disabled_pairs = getattr(spec, "disabled_pairs", frozenset())
        chain.grasp_depth = float(getattr(spec, "grasp_depth", 0.0))
        chain.grasp_width = getattr(spec, "grasp_width", None)
        chain.world = world
        return chain

    def manip_columns(self) -> np.ndarray:
        j = self.joints[self.index[MANIP]]
        return np.arange(j.offset, j.offset + 6)

    def _joint_consts(self) -> list[tuple]:
        """Per joint, what FK needs that does not depend on x (built once): whether the
        origin rotation / offset are trivial, for revolute joints [a]x and [a]x^2, and
        (k, sign) when the axis is a coordinate axis +-e_k (URDF arms almost always:
        then its world direction is a column of the joint frame, no product)."""
        if self._consts is None:
            out = []
            for j in self.joints:
                ax = np.asarray(j.axis, float)
                K = skew(ax)
                unit = np.flatnonzero(ax)
                k, sg = (int(unit[0]), float(ax[unit[0]])) if len(unit) == 1 and abs(ax[unit[0]]) == 1.0 else (-1, 0.0)
                out.append((bool(np.array_equal(j.R0, _EYE)), bool(not np.any(j.t0)), K, K @ K, k, sg))
            self._consts = out
        return self._consts

    def fk(self, X: np.ndarray) -> KinState:
        """Poses of all frames and the DOF motion data for configurations X (B, n)."""
        X = np.atleast_2d(X)
        B, F = X.shape[0], len(self.joints)
        R = np.empty((B, F, 3, 3))
        p = np.empty((B, F, 3))
        axes = np.zeros((B, self.n, 3))
        anchors = np.zeros((B, self.n, 3))
        if len(self.static):
            if self._static_poses is None:
                R1, p1 = np.empty((1, F, 3, 3)), np.empty((1, F, 3))
                self._run(R1, p1, axes[:1].copy(), anchors[:1].copy(), X[:1], self.static)
                self._static_poses = (R1[0, self.static], p1[0, self.static])
            Rs, ps = self._static_poses
            s = self.static
            if s[-1] - s[0] + 1 == len(s):  # a block (objects at the end): no fancy indexing
                R[:, s[0]: s[-1] + 1] = Rs
                p[:, s[0]: s[-1] + 1] = ps
            else:
                R[:, s] = Rs
                p[:, s] = ps
        self._run(R, p, axes, anchors, X, self.moving)
        return KinState(R, p, axes, anchors, self.rot, self.anc)

    def _run(self, R: np.ndarray, p: np.ndarray, axes: np.ndarray, anchors: np.ndarray, X: np.ndarray,
             frames: np.ndarray) -> None:
        """The FK recursion over ``frames`` (in topological order; their parents done)."""
        consts = self._joint_consts()
        B = X.shape[0]
        for i in frames:
            j = self.joints[i]
            r0_eye, t0_zero, Ka, KKa, k, sg = consts[i]
            if j.parent >= 0:
                Rp, pp = R[:, j.parent], p[:, j.parent]
                Rb = Rp if r0_eye else _mat_const(Rp, j.R0)
                pb = pp if t0_zero else pp + _vec_const(Rp, j.t0)
            else:
                Rb = np.broadcast_to(j.R0, (B, 3, 3))
                pb = np.broadcast_to(j.t0, (B, 3))
            o = j.offset
            if j.type == "fixed":
                R[:, i], p[:, i] = Rb, pb
            elif j.type == "revolute":
                q = X[:, o, None]
                # Rodrigues: Rb (I + sin q [a]x + (1 - cos q) [a]x^2), one stacked product. (Summing
                # its two nonzero terms per column by hand for coordinate axes is ~2x faster but
                # rounds differently in the last bit, and KOMO's iterates follow such bits.)
                qq = q[:, :, None]
                np.matmul(Rb, np.sin(qq) * Ka + (1.0 - np.cos(qq)) * KKa, out=R[:, i])
                R[:, i] += Rb
                axes[:, o] = Rb[:, :, k] if k >= 0 and sg > 0 else (-Rb[:, :, k] if k >= 0 else Rb @ j.axis)
                p[:, i] = pb
                anchors[:, o] = pb
            elif j.type == "prismatic":
                a = _vec_const(Rb, j.axis)
                R[:, i] = Rb
                p[:, i] = pb + a * X[:, o, None]
                axes[:, o] = a
            elif j.type == "planar":
                ex, ey = Rb[:, :, 0], Rb[:, :, 1]
                p[:, i] = pb + ex * X[:, o, None] + ey * X[:, o + 1, None]
                c, sn = np.cos(X[:, o + 2, None]), np.sin(X[:, o + 2, None])
                Ri = R[:, i]
                Ri[:, :, 0] = c * ex + sn * ey  # Rb @ rot_z(yaw), column by column
                Ri[:, :, 1] = c * ey - sn * ex
                Ri[:, :, 2] = Rb[:, :, 2]
                axes[:, o] = ex
                axes[:, o + 1] = ey
                axes[:, o + 2] = Rb[:, :, 2]
                anchors[:, o + 2] = p[:, i]
            elif j.type == "free":
                q = X[:, o: o + 6]
                p[:, i] = pb + (Rb @ q[:, :3, None])[..., 0]
                # exp([r]x) and its left Jacobian share theta, [r]x and [r]x^2
                r = q[:, 3:6]
                theta = np.sqrt((r * r).sum(axis=1))
                a, b, c = sinc_terms(theta)
                Kr = skew(r)
                KK = Kr @ Kr
                R[:, i] = Rb @ (_EYE + a[:, None, None] * Kr + b[:, None, None] * KK)
                axes[:, o: o + 3] = np.swapaxes(Rb, 1, 2)  # columns of Rb
                W = Rb @ (_EYE + b[:, None, None] * Kr + c[:, None, None] * KK)  # world angular velocity per r-dot
                axes[:, o + 3: o + 6] = np.swapaxes(W, 1, 2)
                anchors[:, o + 3: o + 6] = p[:, i][:, None, :]
            else:
                raise ValueError(f"joint '{j.name}': unknown type '{j.type}'")


def _mat_const(A: np.ndarray, M: np.ndarray) -> np.ndarray:
    """A (B, 3, 3) @ M (3, 3) as one (3B, 3) @ (3, 3) BLAS product: numpy's stacked
    matmul loops over the B small products (measured ~6x slower at B = 1000)."""
    B = A.shape[0]
    return (np.ascontiguousarray(A).reshape(3 * B, 3) @ M).reshape(B, 3, 3)


def _vec_const(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A (B, 3, 3) @ v (3,) as one (3B, 3) @ (3,) product (see :func:`_mat_const`)."""
    B = A.shape[0]
    return (np.ascontiguousarray(A).reshape(3 * B, 3) @ v).reshape(B, 3)


def default_chain() -> Chain:
    """The default robot of ``geometry/robots/default.yaml`` plus the manipulation frame."""
    from hybrid.world import load_robot

    return Chain.from_robot(load_robot("default"))


# ----------------------------------------------------------------------------- frames and worlds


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
    world-frame angular velocity. Where most frames are fixed (a scene's objects)
    only the frames some joint moves carry Jacobian rows (the rest are exactly
    zero) and the full (T, F, 3, n) arrays are built on first access, while
    ``jpos(frame)`` / ``jang(frame)`` and the feature helpers below never
    materialize them; for a robot every frame has its row and the arrays are those
    rows. ``state`` is the tree's :class:`KinState` of the same FK.
    """

    def __init__(self, world: "World", pos: np.ndarray, rot: np.ndarray,
                 Jp: np.ndarray | None = None, Ja: np.ndarray | None = None,
                 state: KinState | None = None, rows: np.ndarray | None = None) -> None:
        self.world = world
        # frame -> its row in the Jacobian arrays (-1: no joint moves it, zero Jacobian)
        self.rows = world.moving_row if rows is None else rows
        self.pos = pos
        self.rot = rot
        self.state = state  # the tree's FK (KOMO's view of the same poses)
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
            assert self._Jp is not None and self._Ja is not None
            if self._Jp.shape[1] == F:  # rows for every frame: they are the arrays
                self._full = (self._Jp, self._Ja)
                return self._full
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
        assert J is not None
        k = self.rows[self._i(frame)]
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
        joints = [ChainJoint(f.name, f.joint, int(parent_idx[i]), np.asarray(f.axis, float),
                             np.asarray(f.origin_R, float), np.asarray(f.origin_t, float), starts[i], f.dofs)
                  for i, f in enumerate(self.frames)]
        tree = Chain(joints, names)
        object.__setattr__(self, "tree", tree)
        # ancestor mask: dof j moves frame f iff its joint is on f's path to the root
        object.__setattr__(self, "ancestor_mask", tree.anc)
        F = len(self.frames)
        row = np.full(F, -1, dtype=int)
        row[tree.moving] = np.arange(len(tree.moving))
        object.__setattr__(self, "moving", tree.moving)
        object.__setattr__(self, "moving_row", row)
        object.__setattr__(self, "rot_dof", tree.rot)

    # ------------------------------------------------------------------ layout

    index: Mapping[str, int] = field(init=False, repr=False, compare=False)
    n: int = field(init=False, repr=False, compare=False)
    tree: Chain = field(init=False, repr=False, compare=False)  # the compiled tree: the FK
    parent_idx: np.ndarray = field(init=False, repr=False, compare=False)  # (F,) -1 = world
    ancestor_mask: np.ndarray = field(init=False, repr=False, compare=False)  # (F, n) dof moves frame
    moving: np.ndarray = field(init=False, repr=False, compare=False)  # frames some joint moves
    moving_row: np.ndarray = field(init=False, repr=False, compare=False)  # frame -> row, -1 static
    rot_dof: np.ndarray = field(init=False, repr=False, compare=False)  # (n,) rotational dofs
    _starts: tuple[int, ...] = field(init=False, repr=False, compare=False)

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

    def fk(self, Q: np.ndarray, jacobians: bool = True) -> FK:
        """Poses of all frames for Q of shape (T, n) (or (n,)), optionally with the
        position and angular Jacobians of the frames some joint moves."""
        Q = np.asarray(Q, dtype=float)
        if Q.ndim == 1:
            Q = Q[None]
        if Q.shape[1] != self.n:
            raise ValueError(f"configuration has {Q.shape[1]} columns, the world has {self.n} DOFs")
        K = self.tree.fk(Q)
        if not jacobians:
            return FK(self, K.p, K.R, state=K)
        if self.n == 0 or len(self.moving) == 0:
            T = Q.shape[0]
            return FK(self, K.p, K.R, np.zeros((T, 0, 3, self.n)), np.zeros((T, 0, 3, self.n)), state=K)
        if 2 * len(self.moving) >= len(self.frames):  # a robot: rows for every frame, no copy later
            Jp, Ja = K.frame_jacobians(slice(None))
            return FK(self, K.p, K.R, Jp, Ja, state=K, rows=np.arange(len(self.frames)))
        Jp, Ja = K.frame_jacobians(self.moving)
        return FK(self, K.p, K.R, Jp, Ja, state=K)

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
            new = replace(old, parent=new_parent, joint="free", origin_R=np.eye(3), origin_t=np.zeros(3),
                          limits=_free_limits(), home=qj)
        else:
            yaw = float(np.arctan2(R_rel[1, 0], R_rel[0, 0]))
            Ro = R_rel @ rot_z(np.array(-yaw))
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
