"""Aircraft attitude as a rotation of the body axes into the arena's East-North-Up world.

The simulator reports 3-2-1 Euler angles (yaw = true heading, pitch, roll) of the body axes
(x forward, y right wing, z down) relative to the local North-East-Down frame. The replay
world is ENU. The rotation that carries a body-frame vector into ENU is::

    R_enu<-body = T @ R_ned<-body,   T = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]

``T`` (ENU from NED: swap x and y, flip z) is a proper rotation, pi about (1, 1, 0)/sqrt(2),
so the product is a proper rotation too, and a mesh drawn in body axes keeps its handedness.

Quaternions are ``(x, y, z, w)``, rerun's order, Hamilton convention, and rotate actively:
``v_enu = q v_body q*``. Everything is vectorised over frames.
"""

from __future__ import annotations

import math

import numpy as np

#: ENU-from-NED rotation (pi about (1, 1, 0)/sqrt(2)) as an (x, y, z, w) quaternion.
Q_ENU_FROM_NED = np.array([math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0])
#: The same rotation as a matrix.
ENU_FROM_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of (..., 4) xyzw quaternions."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


def quat_ned_from_body(roll_rad, pitch_rad, yaw_rad) -> np.ndarray:
    """(n, 4) xyzw quaternions of the body axes relative to local NED (3-2-1 Euler)."""
    hr, hp, hy = (0.5 * np.asarray(v, dtype=np.float64) for v in (roll_rad, pitch_rad, yaw_rad))
    cr, sr = np.cos(hr), np.sin(hr)
    cp, sp = np.cos(hp), np.sin(hp)
    cy, sy = np.cos(hy), np.sin(hy)
    return np.stack([
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ], axis=-1)


def quat_enu_from_body(roll_rad, pitch_rad, yaw_rad) -> np.ndarray:
    """(n, 4) xyzw quaternions that rotate body-frame vectors (FRD) into ENU, unit norm."""
    q = quat_multiply(Q_ENU_FROM_NED, quat_ned_from_body(roll_rad, pitch_rad, yaw_rad))
    # Canonical sign (w >= 0): the same attitude always gives the same numbers.
    return np.where(q[..., 3:4] < 0.0, -q, q)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of (..., 4) xyzw unit quaternions."""
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)
