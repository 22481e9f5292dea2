"""Rotation helpers: XYZ Euler angles and geodesic interpolation on SO(3)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

try:  # Shepperd's method row by row, compiled (drfctl/_kernels.c): numpy's bits, ~100 x
    from drfctl._kernels import quaternions as _quaternions
except ImportError:  # pragma: no cover - a source tree without the build step
    _quaternions = None


def pose_error(
    position: np.ndarray,
    rotation: np.ndarray,
    target_position: np.ndarray,
    target_rotation: np.ndarray,
) -> np.ndarray:
    """[p_target - p (m); log3(R_target R^T) (rad)] in the base-aligned frame, from
    positions (3,) [m] and rotation matrices (3, 3)."""
    err = np.empty(6)
    err[:3] = target_position - position
    err[3:] = pin.log3(target_rotation @ rotation.T)
    return err


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_xyz_deg(angles_deg: np.ndarray) -> np.ndarray:
    """Rotation matrix of intrinsic XYZ Euler angles [deg]: R = Rx(a) Ry(b) Rz(c).

    This is the convention of the paper's poses (10)-(11) ("XYZ Euler angles"),
    read as rotations about the moving axes x, then y', then z''.
    """
    a, b, c = np.deg2rad(np.asarray(angles_deg, dtype=float))
    return rot_x(a) @ rot_y(b) @ rot_z(c)


def slerp(R0: np.ndarray, R1: np.ndarray, tau: float) -> np.ndarray:
    """Geodesic interpolation from ``R0`` (tau = 0) to ``R1`` (tau = 1)."""
    return R0 @ pin.exp3(tau * pin.log3(R0.T @ R1))


def angle_between(R0: np.ndarray, R1: np.ndarray) -> float:
    """Angle [rad] of the relative rotation R0^T R1, in [0, pi]."""
    return float(np.linalg.norm(pin.log3(R0.T @ R1)))


def angles_between(R0: np.ndarray, R1: np.ndarray) -> np.ndarray:
    """Angles [rad] of the relative rotations R0[i]^T R1[i] for stacks (N, 3, 3).

    atan2(|skew part|, (trace - 1) / 2): accurate for small angles too (arccos of the
    trace alone loses half the digits there).
    """
    M = np.einsum("nji,njk->nik", R0, R1)
    skew = 0.5 * np.stack(
        [M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]], axis=1
    )
    cos = 0.5 * (np.trace(M, axis1=1, axis2=2) - 1.0)
    return np.arctan2(np.linalg.norm(skew, axis=1), cos)


def quaternions_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) as x, y, z, w, w >= 0, of rotation matrices (N, 3, 3).

    Shepperd's method, branch per row on the largest of w, x, y, z for accuracy: by the
    compiled kernel where built (the same bits as :func:`quaternions_xyzw_numpy`, tested;
    100 rotations in ~2 us against ~200 us, the run log's writer calls it three times a
    batch), else by numpy.
    """
    R = np.asarray(R, dtype=float)
    if _quaternions is not None and R.ndim == 3 and R.shape[1:] == (3, 3):
        q = np.empty((len(R), 4))
        _quaternions(np.ascontiguousarray(R), q)
        return q
    return quaternions_xyzw_numpy(R)


def quaternions_xyzw_numpy(R: np.ndarray) -> np.ndarray:
    """:func:`quaternions_xyzw` by numpy, vectorised over the rows (the reference)."""
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    diag = np.stack([m00 + m11 + m22, m00 - m11 - m22, -m00 + m11 - m22, -m00 - m11 + m22], 1)
    k = np.argmax(diag, axis=1)
    s = np.sqrt(1.0 + diag[np.arange(len(R)), k]) * 2.0  # 4 |largest component|
    a = R[:, 2, 1] - R[:, 1, 2]
    b = R[:, 0, 2] - R[:, 2, 0]
    c = R[:, 1, 0] - R[:, 0, 1]
    d = R[:, 0, 1] + R[:, 1, 0]
    e = R[:, 0, 2] + R[:, 2, 0]
    f = R[:, 1, 2] + R[:, 2, 1]
    q = np.empty((len(R), 4))
    rows = [  # (x, y, z, w) for k = w, x, y, z largest
        (a / s, b / s, c / s, 0.25 * s),
        (0.25 * s, d / s, e / s, a / s),
        (d / s, 0.25 * s, f / s, b / s),
        (e / s, f / s, 0.25 * s, c / s),
    ]
    for branch, (x, y, z, w) in enumerate(rows):
        sel = k == branch
        q[sel] = np.stack([x[sel], y[sel], z[sel], w[sel]], axis=1)
    q *= np.where(q[:, 3:4] < 0.0, -1.0, 1.0)
    return q


def euler_xyz_deg_of(R: np.ndarray) -> np.ndarray:
    """The intrinsic XYZ Euler angles [deg] of rotation matrix ``R`` (the inverse of
    :func:`euler_xyz_deg`; at the gimbal lock b = +-90 deg, c is taken as 0)."""
    b = np.arcsin(np.clip(R[0, 2], -1.0, 1.0))
    if abs(R[0, 2]) < 1.0 - 1e-12:
        a = np.arctan2(-R[1, 2], R[2, 2])
        c = np.arctan2(-R[0, 1], R[0, 0])
    else:
        a, c = np.arctan2(R[2, 1], R[1, 1]), 0.0
    return np.rad2deg(np.array([a, b, c]))
