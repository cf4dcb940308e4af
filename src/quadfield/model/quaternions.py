"""Quaternions of the attitude convention (design §1), for the outputs that speak them (ROS 2
bags, the Foxglove view): x, y, z, w order, R_WB = Rz(psi) Ry(theta) Rx(phi). Plain numpy: the
loop itself never needs them (MuJoCo's w-first ones are ``physics.mujoco_plant``'s)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def quaternion_from_rpy(phi: Any, theta: Any, psi: Any) -> np.ndarray:
    """(..., 4) quaternions x, y, z, w of R_WB = Rz(psi) Ry(theta) Rx(phi) (angles in rad,
    scalars or arrays of one shape); w >= 0 is not enforced (the ZYX product's sign)."""
    hf, ht, hp = (np.asarray(a, dtype=float) * 0.5 for a in (phi, theta, psi))
    cf, sf, ct, st, cp, sp = np.cos(hf), np.sin(hf), np.cos(ht), np.sin(ht), np.cos(hp), np.sin(hp)
    return np.stack(
        [
            sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp,
            cf * ct * cp + sf * st * sp,
        ],
        axis=-1,
    )


def rpy_from_quaternion(q: Any) -> np.ndarray:
    """(..., 3) roll, pitch, yaw (rad) of quaternions (..., 4) x, y, z, w (the ZYX angles of
    ``quaternion_from_rpy``: pitch in [-pi/2, pi/2], roll and yaw in (-pi, pi])."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    phi = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    psi = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([phi, theta, psi], axis=-1)


def quaternion_from_matrix(R: Any) -> np.ndarray:
    """(4,) unit quaternion x, y, z, w of a rotation matrix R (3, 3) (Shepperd's method)."""
    m = np.asarray(R, dtype=float).reshape(3, 3)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4)
    elif m[0, 0] >= m[1, 1] and m[0, 0] >= m[2, 2]:
        s = 2.0 * math.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0))
        q = (s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] >= m[2, 2]:
        s = 2.0 * math.sqrt(max(1.0 + m[1, 1] - m[0, 0] - m[2, 2], 0.0))
        q = ((m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(max(1.0 + m[2, 2] - m[0, 0] - m[1, 1], 0.0))
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s)
    out = np.array(q)
    return out / np.linalg.norm(out)


def quaternion_z_to(axis: Any) -> np.ndarray:
    """(4,) unit quaternion x, y, z, w of a rotation taking +z onto the direction ``axis`` (3,)
    (its turn about the axis unspecified: for shapes symmetric about it, a cylinder's axis or
    a slab's normal). Built from an orthonormal frame around the axis, so it is exact to
    rounding for every axis, -z and its neighbours too."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(helper, a)
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    return quaternion_from_matrix(np.column_stack([u, v, a]))
