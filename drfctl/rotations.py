"""Rotation helpers: XYZ Euler angles and geodesic interpolation on SO(3)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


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
