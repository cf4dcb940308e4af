"""Attitude conventions (design §1): R_WB = Rz(psi) Ry(theta) Rx(phi), Euler kinematics.

The compiled loop computes the trigonometry of an attitude once per evaluation
(``attitude_trig``) and hands it to every stage; the ``*_from_trig`` kernels take it.
"""

import math
from typing import NamedTuple

import numpy as np
from numba import njit


class Trig(NamedTuple):
    """Sines and cosines of roll phi, pitch theta, yaw psi (and tan(theta))."""

    cf: float
    sf: float
    ct: float
    st: float
    tt: float
    cp: float
    sp: float


@njit(cache=True, error_model="numpy", inline="always")
def attitude_trig(phi: float, theta: float, psi: float) -> Trig:
    """The Trig record of an attitude (angles in rad)."""
    ct = math.cos(theta)
    st = math.sin(theta)
    return Trig(math.cos(phi), math.sin(phi), ct, st, st / ct, math.cos(psi), math.sin(psi))


@njit(cache=True, error_model="numpy", inline="always")
def rotation_from_trig(tr: Trig) -> tuple:
    """Entries of R_WB (dimensionless), row-major 9-tuple, shape (9,) as a tuple so the loop
    allocates nothing."""
    return (
        tr.cp * tr.ct,
        tr.cp * tr.st * tr.sf - tr.sp * tr.cf,
        tr.cp * tr.st * tr.cf + tr.sp * tr.sf,
        tr.sp * tr.ct,
        tr.sp * tr.st * tr.sf + tr.cp * tr.cf,
        tr.sp * tr.st * tr.cf - tr.cp * tr.sf,
        -tr.st,
        tr.ct * tr.sf,
        tr.ct * tr.cf,
    )


@njit(cache=True, error_model="numpy", inline="always")
def euler_rates_from_trig(tr: Trig, p: float, q: float, r: float) -> tuple:
    """Euler angle rates (phi_dot, theta_dot, psi_dot) in rad/s from body rates, eq. (4)."""
    phi_dot = p + tr.sf * tr.tt * q + tr.cf * tr.tt * r
    theta_dot = tr.cf * q - tr.sf * r
    psi_dot = (tr.sf * q + tr.cf * r) / tr.ct
    return phi_dot, theta_dot, psi_dot


@njit(cache=True, error_model="numpy")
def rotation_WB(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rotation matrix R_WB (3x3) from roll, pitch, yaw (rad): body vectors to world."""
    return np.array(rotation_from_trig(attitude_trig(phi, theta, psi))).reshape(3, 3)


@njit(cache=True, error_model="numpy")
def euler_rates(phi: float, theta: float, p: float, q: float, r: float) -> tuple:
    """Euler angle rates (phi_dot, theta_dot, psi_dot) in rad/s from body rates (rad/s)."""
    return euler_rates_from_trig(attitude_trig(phi, theta, 0.0), p, q, r)


@njit(cache=True, error_model="numpy", inline="always")
def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to (-pi, pi] (rad)."""
    if -math.pi < angle_rad <= math.pi:
        return angle_rad
    wrapped = angle_rad - 2.0 * math.pi * math.ceil((angle_rad - math.pi) / (2.0 * math.pi))
    # the quotient can round onto a whole number and leave the result a few ulps outside
    if wrapped > math.pi:
        wrapped -= 2.0 * math.pi
    elif wrapped <= -math.pi:
        wrapped += 2.0 * math.pi
    return wrapped
