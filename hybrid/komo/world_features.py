"""Kinematic features for KOMO terms: frame poses, relative poses, grasp/place, collisions.

Every feature is batched over time slices (``evaluate(X, t)`` with X (B, n))
and returns dense per-slice Jacobians over all n coordinates; the problem
adapter places them in the banded trajectory Jacobian. ``evaluate_fk`` takes
forward kinematics already computed: the adapter runs FK once per evaluation
for the whole trajectory and hands each kinematic feature its slices.

Orientation is compared through frame axes (R e_x, R e_z: 6 numbers) rather than
a rotation vector or quaternion: the residual is smooth everywhere, zero iff
the rotations agree, and its Jacobian is -[v]x J_ang, with no angle wrapping or
sign ambiguity. A "6-D" pose equality is therefore 3 position + 6 axis rows.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hybrid.komo.kin import Chain, KinState, cross
from hybrid.world.rotations import skew

_AXES = (0, 2)


def _axis_rows(R: np.ndarray, Jw: np.ndarray, axes=_AXES) -> tuple[np.ndarray, np.ndarray]:
    """Values R e_a (B, 3*len(axes)) and Jacobians -[R e_a]x Jw."""
    ys, Js = [], []
    for a in axes:
        v = R[:, :, a]
        ys.append(v)
        Js.append(-skew(v) @ Jw)
    return np.concatenate(ys, axis=1), np.concatenate(Js, axis=1)


@dataclass
class _OnFrame:
    """What every feature of one frame shares: all columns (the chain's FK reaches
    them), the frame's index, and evaluation through FK."""

    chain: Chain
    frame: str

    def __post_init__(self) -> None:
        self.columns = np.arange(self.chain.n)
        self.f = self.chain.index[self.frame]

    def evaluate(self, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.evaluate_fk(self.chain.fk(X), X, t)

    def evaluate_fk(self, K: KinState, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError


@dataclass
class FramePosition(_OnFrame):
    """World position of a point ``offset`` (in frame coordinates) on frame ``frame``."""

    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    dim: int = 3

    def __post_init__(self) -> None:
        super().__post_init__()
        self.offset = np.asarray(self.offset, float)

    def evaluate_fk(self, K: KinState, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pt = K.p[:, self.f] + K.R[:, self.f] @ self.offset
        return pt, K.pos_jac(self.f, pt)


@dataclass
class FrameOrientation(_OnFrame):
    """The frame's x and z axes in world coordinates (6 numbers)."""

    dim: int = 6

    def evaluate_fk(self, K: KinState, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _axis_rows(K.R[:, self.f], K.ang_jac(self.f))


@dataclass
class FrameHeight(_OnFrame):
    """World z of the frame's origin (1 number): "stay above h" is this feature as an
    INEQ with scale -1 and target h."""

    dim: int = 1

    def evaluate_fk(self, K: KinState, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = K.p[:, self.f]
        return p[:, 2:3], K.pos_jac(self.f, p)[:, 2:3]


@dataclass
class FrameAxis(_OnFrame):
    """One axis of the frame (default z) in world coordinates (3 numbers): "the
    gripper points down" is this feature of the gripper EQ (0, 0, -1)."""

    axis: int = 2
    dim: int = 3

    def evaluate_fk(self, K: KinState, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _axis_rows(K.R[:, self.f], K.ang_jac(self.f), axes=(self.axis,))


@dataclass
class FrameAxisNormal(_OnFrame):
    """(R e_axis) . w_t: one axis of the frame (default y) against a world direction
    given per time slice (``normals`` (T, 3), row t used at slice t), 1 number. As an
    EQ with target 0 it holds a two-finger hand's roll: with z along the approach,
    y . w = 0 leaves y = +-(the closing axis), either finger on either face, and the
    row's gradient (u x w)^T J_ang is largest exactly there (no sign to choose, no
    degenerate root, unlike a 3-row u x n = 0)."""

    normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    axis: int = 1
    dim: int = 1

    def __post_init__(self) -> None:
        super().__post_init__()
        self.normals = np.asarray(self.normals, float).reshape(-1, 3)

    def evaluate_fk(self, K: KinState, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = K.R[:, self.f, :, self.axis]
        w = self.normals[np.asarray(t, np.int64)]
        y = np.einsum("bc,bc->b", u, w)[:, None]
        return y, np.einsum("bc,bcn->bn", cross(u, w), K.ang_jac(self.f))[:, None, :]


@dataclass
class FramePose(_OnFrame):
    """Position (3) and x/z axes (6) of a frame: the grasp and place equalities use it
    with the object's (or the placement's) pose as target, see :func:`pose_target`."""

    dim: int = 9

    def evaluate_fk(self, K: KinState, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = K.p[:, self.f]
        ya, Ja = _axis_rows(K.R[:, self.f], K.ang_jac(self.f))
        return np.concatenate([p, ya], axis=1), np.concatenate([K.pos_jac(self.f, p), Ja], axis=1)


def pose_target(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The :class:`FramePose` value of a pose (R, p): the target of grasp/place terms."""
    R = np.asarray(R, float)
    return np.concatenate([np.asarray(p, float), *(R[:, a] for a in _AXES)])


@dataclass
class RelativePose:
    """Pose of frame ``b`` in frame ``a``: R_a^T (p_b - p_a) and R_a^T R_b e_{x,z} (9 numbers).

    With order 1 and type EQ it is "zero relative velocity" (an object in hand)."""

    chain: Chain
    a: str
    b: str
    dim: int = 9

    def __post_init__(self) -> None:
        self.columns = np.arange(self.chain.n)
        self.fa, self.fb = self.chain.index[self.a], self.chain.index[self.b]

    def evaluate(self, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.evaluate_fk(self.chain.fk(X), X, t)

    def evaluate_fk(self, K: KinState, X: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Ra, pa, pb = K.R[:, self.fa], K.p[:, self.fa], K.p[:, self.fb]
        RaT = np.swapaxes(Ra, 1, 2)
        v = pb - pa
        Jwa, Jwb = K.ang_jac(self.fa), K.ang_jac(self.fb)
        Jv = K.pos_jac(self.fb, pb) - K.pos_jac(self.fa, pa) + skew(v) @ Jwa
        ys, Js = [RaT @ v[..., None]], [RaT @ Jv]
        for ax in _AXES:
            w = K.R[:, self.fb, :, ax]
            ys.append(RaT @ w[..., None])
            Js.append(RaT @ skew(w) @ (Jwa - Jwb))
        return np.concatenate(ys, axis=1)[..., 0], np.concatenate(Js, axis=1)
