"""Rotation helpers, batched over leading axes (numpy only).

Quaternions are (w, x, y, z) throughout, the order python-fcl and trimesh use.
Rotation vectors (axis * angle) parameterize free joints: they are minimal (3
numbers, no unit-norm constraint for the optimizer to keep) and smooth away from
|r| = 2*pi, which a grasp or placement never needs.
"""

from __future__ import annotations

import numpy as np


def skew(v: np.ndarray) -> np.ndarray:
    """[v]x for v of shape (..., 3) -> (..., 3, 3), so that skew(a) @ b = a x b."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternion (w, x, y, z), normalized here -> (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> unit quaternion (w, x, y, z) with w >= 0 (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        q = np.array([(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s])
    elif R[1, 1] > R[2, 2]:
        s = np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        q = np.array([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s])
    else:
        s = np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        q = np.array([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def matrices_to_quats(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations -> (..., 4) unit quaternions (w, x, y, z), w >= 0: the
    batched :func:`matrix_to_quat` (the same branch per matrix, so the same numbers)."""
    R = np.asarray(R, dtype=float)
    shape = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    r00, r11, r22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    tr = r00 + r11 + r22
    c0 = tr > 0
    c1 = ~c0 & (r00 > r11) & (r00 > r22)
    c2 = ~c0 & ~c1 & (r11 > r22)
    c3 = ~(c0 | c1 | c2)
    q = np.empty((R.shape[0], 4))
    with np.errstate(invalid="ignore", divide="ignore"):
        for c, diag, idx in ((c0, tr + 1.0, 0), (c1, 1.0 + r00 - r11 - r22, 1),
                             (c2, 1.0 + r11 - r00 - r22, 2), (c3, 1.0 + r22 - r00 - r11, 3)):
            if not c.any():
                continue
            Rc = R[c]
            sc = np.sqrt(diag[c]) * 2
            a = np.stack([Rc[:, 2, 1] - Rc[:, 1, 2], Rc[:, 0, 2] - Rc[:, 2, 0], Rc[:, 1, 0] - Rc[:, 0, 1]], 1)
            b = np.stack([Rc[:, 0, 1] + Rc[:, 1, 0], Rc[:, 0, 2] + Rc[:, 2, 0], Rc[:, 1, 2] + Rc[:, 2, 1]], 1)
            if idx == 0:
                v = np.c_[0.25 * sc, a / sc[:, None]]
            elif idx == 1:
                v = np.c_[a[:, 0] / sc, 0.25 * sc, b[:, 0] / sc, b[:, 1] / sc]
            elif idx == 2:
                v = np.c_[a[:, 1] / sc, b[:, 0] / sc, 0.25 * sc, b[:, 2] / sc]
            else:
                v = np.c_[a[:, 2] / sc, b[:, 1] / sc, b[:, 2] / sc, 0.25 * sc]
            q[c] = v
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.where(q[:, :1] >= 0, 1.0, -1.0)
    return q.reshape(*shape, 4)


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw (URDF convention, R = Rz(yaw) Ry(pitch) Rx(roll))."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rot_z(yaw: np.ndarray) -> np.ndarray:
    """Rotation about z for angles of any shape (...) -> (..., 3, 3)."""
    yaw = np.asarray(yaw, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros(yaw.shape + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 2, 2] = 1.0
    return out


def axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation about a fixed unit axis (3,) by angles (...) -> (..., 3, 3) (Rodrigues)."""
    angle = np.asarray(angle, dtype=float)
    K = skew(np.asarray(axis, dtype=float))
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def sinc_terms(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """a = sin t / t, b = (1 - cos t) / t^2, c = (t - sin t) / t^3, series near 0 (the
    coefficients of the rotation-vector exponential and its Jacobian; shared with
    the KOMO chain FK)."""
    t2 = theta * theta
    small = theta < 1e-4
    ts = np.where(small, 1.0, theta)
    a = np.where(small, 1 - t2 / 6, np.sin(ts) / ts)
    b = np.where(small, 0.5 - t2 / 24, (1 - np.cos(ts)) / (ts * ts))
    c = np.where(small, 1 / 6 - t2 / 120, (ts - np.sin(ts)) / (ts * ts * ts))
    return a, b, c


def rotvec_to_matrix(r: np.ndarray) -> np.ndarray:
    """exp([r]x) for r of shape (..., 3)."""
    r = np.asarray(r, dtype=float)
    theta = np.linalg.norm(r, axis=-1)
    a, b, _ = sinc_terms(theta)
    K = skew(r)
    return np.eye(3) + a[..., None, None] * K + b[..., None, None] * (K @ K)


def rotvec_left_jacobian(r: np.ndarray) -> np.ndarray:
    """J_l(r) with d/dt exp([r]) = [J_l(r) r_dot]x exp([r]) (space-frame angular velocity)."""
    r = np.asarray(r, dtype=float)
    theta = np.linalg.norm(r, axis=-1)
    _, b, c = sinc_terms(theta)
    K = skew(r)
    return np.eye(3) + b[..., None, None] * K + c[..., None, None] * (K @ K)


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """log of a single rotation matrix -> rotation vector (3,)."""
    R = np.asarray(R, dtype=float)
    cos_t = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    theta = float(np.arccos(cos_t))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if theta < 1e-8:
        return 0.5 * w
    if np.pi - theta < 1e-6:
        # axis from the symmetric part: R = 2 a a^T - I at theta = pi
        A = (R + np.eye(3)) / 2
        i = int(np.argmax(np.diag(A)))
        axis = A[:, i] / np.sqrt(max(A[i, i], 1e-300))
        return axis * theta
    return w * (theta / (2 * np.sin(theta)))


def yaw_of(R: np.ndarray) -> float:
    """Heading of a rotation's x axis in the world xy plane."""
    return float(np.arctan2(R[1, 0], R[0, 0]))
