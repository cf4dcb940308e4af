"""Differential flatness: the model's extended state from the outputs and their derivatives.

Used to show the chain plant (which integrates only [x, y, z, psi] and derivatives) in the
same signals as the model: attitude, body rates, thrust U1 and eta.
"""

import math

import numpy as np
from numba import njit

from quadfield.model import state as S
from quadfield.model.frames import attitude_trig, rotation_from_trig


@njit(cache=True, error_model="numpy")
def extended_state_from_flat(
    vel: np.ndarray, acc: np.ndarray, jerk: np.ndarray, psi: float, psi_dot: float, vp, out
) -> None:
    """Fill ``out[3:14]`` (attitude, velocity, body rates, U1, eta) from the flat outputs.

    ``vel`` (m/s), ``acc`` (m/s^2), ``jerk`` (m/s^3) in W; ``psi`` (rad), ``psi_dot`` (rad/s).
    Inverts ``a = R e3 U1/m - g e3`` and ``jerk = R [q U1, -p U1, eta]/m``; positions are left
    to the caller. Requires a + g e3 != 0 (positive thrust).
    """
    m, g = vp.mass_kg, vp.gravity_m_per_s2
    tx, ty, tz = acc[0], acc[1], acc[2] + g
    norm = math.sqrt(tx * tx + ty * ty + tz * tz)
    U1 = m * norm
    cp, sp = math.cos(psi), math.sin(psi)
    # b = Rz(-psi) z_B = [c(phi) s(theta), -s(phi), c(phi) c(theta)]
    b0 = (cp * tx + sp * ty) / norm
    b1 = (-sp * tx + cp * ty) / norm
    b2 = tz / norm
    phi = math.atan2(-b1, math.sqrt(b0 * b0 + b2 * b2))
    theta = math.atan2(b0, b2)
    R = rotation_from_trig(attitude_trig(phi, theta, psi))
    s0 = m * (R[0] * jerk[0] + R[3] * jerk[1] + R[6] * jerk[2])
    s1 = m * (R[1] * jerk[0] + R[4] * jerk[1] + R[7] * jerk[2])
    s2 = m * (R[2] * jerk[0] + R[5] * jerk[1] + R[8] * jerk[2])
    q = s0 / U1
    p = -s1 / U1
    r = (psi_dot * math.cos(theta) - math.sin(phi) * q) / math.cos(phi)
    out[S.PHI], out[S.THETA], out[S.PSI] = phi, theta, psi
    out[S.VX], out[S.VY], out[S.VZ] = vel[0], vel[1], vel[2]
    out[S.P], out[S.Q], out[S.R] = p, q, r
    out[S.U1], out[S.ETA] = U1, s2
