"""Batched forward kinematics with geometric Jacobians for KOMO features.

KOMO's own small FK over a :class:`hybrid.world.RobotSpec` chain plus the
virtual 6-DoF *manipulation frame* of paper section 4.2 (a free joint under the
gripper, so x_t in R^{n+6}). It exists here so the motion optimizer did not wait
for the shared kinematics module; it reads the same robot files
(``hybrid.world.load_robot``) and uses the shared rotation helpers.

Why geometric Jacobians: every feature needs d(point on frame f)/dx and the
angular Jacobian of f. Both follow from one pass that records, per DOF, its
world axis, its world anchor and whether it rotates or translates:
J_pos[:, c] = axis_c x (p - anchor_c) for rotational DOFs and axis_c for
translational ones, masked by ancestry. All arrays are batched over B
configurations; the only Python loop is over joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybrid.world.rotations import sinc_terms, skew

from hybrid.world.kinematics import MANIP  # the virtual manipulation frame: one name for both


@dataclass(frozen=True)
class ChainJoint:
    name: str
    type: str  # fixed | revolute | prismatic | planar | free
    parent: int  # index of the parent frame, -1 = world
    axis: np.ndarray
    R0: np.ndarray
    t0: np.ndarray
    offset: int  # first column in x
    dofs: int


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
            self.axr = axT * self.rot
            self.lin0 = np.where(self.rot, np.swapaxes(cross(self.anchors, self.axes), 1, 2), axT)

    def take(self, rows: np.ndarray | slice) -> KinState:
        """The FK of a subset of the batch (slices of a trajectory; a slice gives views)."""
        if isinstance(rows, slice) and rows == slice(None):
            return self
        return KinState(self.R[rows], self.p[rows], self.axes[rows], self.anchors[rows], self.rot, self.anc,
                        self.axr[rows], self.lin0[rows])

    def point_jac(self, b: np.ndarray | slice, f: np.ndarray | int, points: np.ndarray) -> np.ndarray:
        """d points / dx for points (M, 3) rigidly attached to frame(s) f at batch rows b -> (M, 3, n)."""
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
        axr = self.axr if b is None else self.axr[b]
        mask = self.anc[f]
        return axr * (mask[:, None, :] if mask.ndim == 2 else mask)


class Chain:
    """A kinematic tree of joints (one frame per joint), in topological order."""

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
        self.contact_frames = tuple(contact_frames) or ((gripper,) if gripper else ())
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

    @staticmethod
    def from_robot(spec, manipulation_frame: bool = True) -> Chain:
        """From a :class:`hybrid.world.RobotSpec`; appends the free manipulation frame under the gripper."""
        joints, names, shapes, lims, home = [], [], {}, [], []
        off = 0
        for js in spec.joints:
            parent = -1 if js.parent == "world" else names.index(js.parent)
            joints.append(ChainJoint(js.name, js.type, parent, np.asarray(js.axis, float),
                                     np.asarray(js.origin.R, float), np.asarray(js.origin.t, float), off, js.dofs))
            names.append(js.name)
            shapes[js.name] = list(js.shapes)
            lims.append(np.asarray(js.limits, float).reshape(-1, 2))
            home.append(np.asarray(js.home, float).ravel())
            off += js.dofs
        if manipulation_frame:
            joints.append(ChainJoint(MANIP, "free", names.index(spec.gripper), np.zeros(3), np.eye(3),
                                     np.zeros(3), off, 6))
            names.append(MANIP)
            lims.append(np.tile([[-np.inf, np.inf]], (6, 1)))
            home.append(np.zeros(6))
        chain = Chain(joints, names, shapes, np.concatenate(lims), np.concatenate(home), spec.gripper,
                      tuple(getattr(spec, "contact_frames", ()) or ()))
        chain.disabled_pairs = getattr(spec, "disabled_pairs", frozenset())
        chain.grasp_depth = float(getattr(spec, "grasp_depth", 0.0))
        return chain

    def manip_columns(self) -> np.ndarray:
        j = self.joints[self.index[MANIP]]
        return np.arange(j.offset, j.offset + 6)

    def _consts(self) -> list[tuple]:
        """Per joint, what FK needs that does not depend on x (built once): whether the
        origin rotation / offset are trivial, and for revolute joints [a]x and [a]x^2."""
        out = []
        for j in self.joints:
            K = skew(np.asarray(j.axis, float))
            out.append((bool(np.allclose(j.R0, np.eye(3), rtol=0.0, atol=0.0)), bool(not np.any(j.t0)), K, K @ K))
        return out

    def fk(self, X: np.ndarray) -> KinState:
        X = np.atleast_2d(X)
        B, F = X.shape[0], len(self.joints)
        consts = self.__dict__.get("_fk_consts")
        if consts is None:
            consts = self.__dict__["_fk_consts"] = self._consts()
        R = np.empty((B, F, 3, 3))
        p = np.empty((B, F, 3))
        axes = np.zeros((B, self.n, 3))
        anchors = np.zeros((B, self.n, 3))
        for i, j in enumerate(self.joints):
            r0_eye, t0_zero, Ka, KKa = consts[i]
            if j.parent >= 0:
                Rp, pp = R[:, j.parent], p[:, j.parent]
                Rb = Rp if r0_eye else Rp @ j.R0
                pb = pp if t0_zero else pp + Rp @ j.t0
            else:
                Rb = np.broadcast_to(j.R0, (B, 3, 3))
                pb = np.broadcast_to(j.t0, (B, 3))
            o = j.offset
            if j.type == "fixed":
                R[:, i], p[:, i] = Rb, pb
            elif j.type == "revolute":
                q = X[:, o, None, None]
                # Rodrigues: Rb (I + sin q [a]x + (1 - cos q) [a]x^2)
                np.matmul(Rb, np.sin(q) * Ka + (1.0 - np.cos(q)) * KKa, out=R[:, i])
                R[:, i] += Rb
                p[:, i] = pb
                axes[:, o] = Rb @ j.axis
                anchors[:, o] = pb
            elif j.type == "prismatic":
                a = Rb @ j.axis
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
        return KinState(R, p, axes, anchors, self.rot, self.anc)


_EYE = np.eye(3)
_EYE.flags.writeable = False


def default_chain() -> Chain:
    """The default robot of ``geometry/robots/default.yaml`` plus the manipulation frame."""
    from hybrid.world import load_robot

    return Chain.from_robot(load_robot("default"))
