"""Attitude conventions (SPEC §1): R_WB = Rz(psi) Ry(theta) Rx(phi), Euler kinematics."""

import math

import numpy as np
from numba import njit


@njit(cache=True)
def rotation_WB(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rotation matrix R_WB (3x3) from roll, pitch, yaw (rad): body vectors to world."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    R = np.empty((3, 3))
    R[0, 0] = cp * ct
    R[0, 1] = cp * st * sf - sp * cf
    R[0, 2] = cp * st * cf + sp * sf
    R[1, 0] = sp * ct
    R[1, 1] = sp * st * sf + cp * cf
    R[1, 2] = sp * st * cf - cp * sf
    R[2, 0] = -st
    R[2, 1] = ct * sf
    R[2, 2] = ct * cf
    return R


@njit(cache=True)
def euler_rates(phi: float, theta: float, p: float, q: float, r: float) -> tuple:
    """Euler angle rates (phi_dot, theta_dot, psi_dot) in rad/s from body rates, eq. (4)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    phi_dot = p + sf * tt * q + cf * tt * r
    theta_dot = cf * q - sf * r
    psi_dot = (sf * q + cf * r) / ct
    return phi_dot, theta_dot, psi_dot


@njit(cache=True)
def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to (-pi, pi] (rad)."""
    return angle_rad - 2.0 * math.pi * math.ceil((angle_rad - math.pi) / (2.0 * math.pi))
