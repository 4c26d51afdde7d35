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

from hybrid.world.rotations import axis_angle, rot_z, rotvec_left_jacobian, rotvec_to_matrix

MANIP = "manip"  # name of the virtual manipulation frame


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


@dataclass
class KinState:
    """FK of a batch: frame rotations R (B, F, 3, 3), positions p (B, F, 3), DOF motion data."""

    R: np.ndarray
    p: np.ndarray
    axes: np.ndarray  # (B, n, 3) world direction of each DOF
    anchors: np.ndarray  # (B, n, 3) a point on each rotational DOF's axis
    rot: np.ndarray  # (n,) bool
    anc: np.ndarray  # (F, n) bool: DOF c moves frame f

    def take(self, rows: np.ndarray) -> KinState:
        """The FK of a subset of the batch (slices of a trajectory)."""
        return KinState(self.R[rows], self.p[rows], self.axes[rows], self.anchors[rows], self.rot, self.anc)

    def pos_jac(self, f: np.ndarray | int, points: np.ndarray) -> np.ndarray:
        """d points / dx, points (B, 3) rigidly attached to frame(s) f -> (B, 3, n)."""
        lin = np.cross(self.axes, points[:, None, :] - self.anchors)  # (B, n, 3)
        J = np.where(self.rot[None, :, None], lin, self.axes)
        mask = self.anc[f]  # (n,) or (B, n)
        J = J * (mask[..., None] if mask.ndim == 2 else mask[None, :, None])
        return np.swapaxes(J, 1, 2)

    def ang_jac(self, f: np.ndarray | int) -> np.ndarray:
        """Angular velocity Jacobian of frame(s) f -> (B, 3, n)."""
        mask = self.anc[f]
        m = (mask if mask.ndim == 2 else mask[None, :]) & self.rot[None, :]
        return np.swapaxes(self.axes * m[..., None], 1, 2)


class Chain:
    """A kinematic tree of joints (one frame per joint), in topological order."""

    def __init__(self, joints: list[ChainJoint], names: list[str], shapes: dict[str, list] | None = None,
                 limits: np.ndarray | None = None, home: np.ndarray | None = None, gripper: str = ""):
        self.joints = joints
        self.names = names
        self.index = {n: i for i, n in enumerate(names)}
        self.n = sum(j.dofs for j in joints)
        self.shapes = shapes or {}
        self.limits = limits if limits is not None else np.tile([[-np.inf, np.inf]], (self.n, 1))
        self.home = home if home is not None else np.zeros(self.n)
        self.gripper = gripper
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
        return Chain(joints, names, shapes, np.concatenate(lims), np.concatenate(home), spec.gripper)

    def manip_columns(self) -> np.ndarray:
        j = self.joints[self.index[MANIP]]
        return np.arange(j.offset, j.offset + 6)

    def fk(self, X: np.ndarray) -> KinState:
        X = np.atleast_2d(X)
        B, F = X.shape[0], len(self.joints)
        R = np.empty((B, F, 3, 3))
        p = np.empty((B, F, 3))
        axes = np.zeros((B, self.n, 3))
        anchors = np.zeros((B, self.n, 3))
        for i, j in enumerate(self.joints):
            if j.parent >= 0:
                Rp, pp = R[:, j.parent], p[:, j.parent]
                Rb = Rp @ j.R0
                pb = pp + Rp @ j.t0
            else:
                Rb = np.broadcast_to(j.R0, (B, 3, 3))
                pb = np.broadcast_to(j.t0, (B, 3))
            q = X[:, j.offset: j.offset + j.dofs]
            o = j.offset
            if j.type == "fixed":
                R[:, i], p[:, i] = Rb, pb
            elif j.type == "revolute":
                R[:, i] = Rb @ axis_angle(j.axis, q[:, 0])
                p[:, i] = pb
                axes[:, o] = Rb @ j.axis
                anchors[:, o] = pb
            elif j.type == "prismatic":
                a = Rb @ j.axis
                R[:, i] = Rb
                p[:, i] = pb + a * q[:, :1]
                axes[:, o] = a
            elif j.type == "planar":
                ex, ey, ez = Rb[:, :, 0], Rb[:, :, 1], Rb[:, :, 2]
                p[:, i] = pb + ex * q[:, :1] + ey * q[:, 1:2]
                R[:, i] = Rb @ rot_z(q[:, 2])
                axes[:, o], axes[:, o + 1], axes[:, o + 2] = ex, ey, ez
                anchors[:, o + 2] = p[:, i]
            elif j.type == "free":
                p[:, i] = pb + np.einsum("bij,bj->bi", Rb, q[:, :3])
                R[:, i] = Rb @ rotvec_to_matrix(q[:, 3:6])
                axes[:, o: o + 3] = np.swapaxes(Rb, 1, 2)  # columns of Rb
                W = Rb @ rotvec_left_jacobian(q[:, 3:6])  # world angular velocity per r-dot
                axes[:, o + 3: o + 6] = np.swapaxes(W, 1, 2)
                anchors[:, o + 3: o + 6] = p[:, i][:, None, :]
            else:
                raise ValueError(f"joint '{j.name}': unknown type '{j.type}'")
        return KinState(R, p, axes, anchors, self.rot, self.anc)


def default_chain() -> Chain:
    """The default robot of ``geometry/robots/default.yaml`` plus the manipulation frame."""
    from hybrid.world import load_robot

    return Chain.from_robot(load_robot("default"))
