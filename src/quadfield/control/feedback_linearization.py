"""Feedback linearization with dynamic extension, report §2 (eqs. 13, 15) with erratum E3.

The extended state is the 12 plant states plus ``U1`` (thrust, N) and ``eta = dU1/dt`` (N/s);
the inputs are ``u~ = [U1~ = d(eta)/dt, U2, U3, U4]``. With outputs ``y = [x, y, z, psi]`` the
relative degrees are [4, 4, 4, 2] and ``u~ = J~^-1 (-l + v)`` gives ``x^(4) = v1..3`` and
``psi'' = v4`` exactly. The model terms ignore drag, as the report's eq. (17) does.

Closed form (design §3), with ``s = [q U1, -p U1, eta]``:
acceleration ``R e3 U1/m - g e3``, jerk ``R s / m``, snap ``R (w x s + ds/dt) / m``.
The ``*_trig`` kernels take the attitude's trigonometry computed once by the loop.
"""

import math

import numpy as np
from numba import njit

from quadfield.model import state as S
from quadfield.model.frames import Trig, attitude_trig, euler_rates_from_trig, rotation_from_trig

FL_OK = 0
FL_SINGULAR_THRUST = 1
FL_SINGULAR_ROLL = 2
FL_SINGULAR_PITCH = 3


@njit(cache=True, error_model="numpy", inline="always")
def model_terms(x: np.ndarray, vp) -> tuple:
    """Drift of the body rates without drag or inputs: (a_p, a_q, a_r) in rad/s^2."""
    p, q, r = x[S.P], x[S.Q], x[S.R]
    Ix, Iy, Iz = vp.inertia_x_kg_m2, vp.inertia_y_kg_m2, vp.inertia_z_kg_m2
    Ir, Om = vp.rotor_inertia_kg_m2, vp.rotor_speed_sum_rad_s
    a_p = (Iy - Iz) / Ix * q * r + Ir / Ix * q * Om
    a_q = (Iz - Ix) / Iy * p * r - Ir / Iy * p * Om
    a_r = (Ix - Iy) / Iz * p * q
    return a_p, a_q, a_r


@njit(cache=True, error_model="numpy", inline="always")
def output_derivatives_trig(x: np.ndarray, tr: Trig, vp, out: np.ndarray) -> None:
    """``output_derivatives`` (out (4, 4): m, m/s, m/s^2, m/s^3; rad, rad/s) with the attitude's
    trigonometry ``tr`` already computed."""
    m, g = vp.mass_kg, vp.gravity_m_per_s2
    U1, eta = x[S.U1], x[S.ETA]
    p, q = x[S.P], x[S.Q]
    R = rotation_from_trig(tr)
    s0, s1, s2 = q * U1, -p * U1, eta
    for i in range(3):
        out[i, 0] = x[S.X + i]
        out[i, 1] = x[S.VX + i]
        out[i, 2] = R[3 * i + 2] * U1 / m
        out[i, 3] = (R[3 * i] * s0 + R[3 * i + 1] * s1 + R[3 * i + 2] * s2) / m
    out[2, 2] -= g
    out[3, 0] = x[S.PSI]
    out[3, 1] = (tr.sf * q + tr.cf * x[S.R]) / tr.ct
    out[3, 2] = 0.0
    out[3, 3] = 0.0


@njit(cache=True, error_model="numpy")
def output_derivatives(x: np.ndarray, vp, out: np.ndarray) -> None:
    """Derivatives of the outputs from the extended state, never by differencing.

    Writes into ``out`` (shape (4, 4)): rows x, y, z, psi; columns derivative order 0..3.
    Position rows: p (m), v (m/s), a (m/s^2), jerk (m/s^3). Psi row: psi (rad), psi_dot
    (rad/s), then zeros (psi'' depends on the input).
    """
    output_derivatives_trig(x, attitude_trig(x[S.PHI], x[S.THETA], x[S.PSI]), vp, out)


@njit(cache=True, error_model="numpy", inline="always")
def singularity_trig(x: np.ndarray, tr: Trig, min_thrust_N: float, min_cos: float) -> int:
    """``singularity`` (guards: U1 in N, |cos|) with the attitude's trigonometry ``tr`` already
    computed."""
    if not x[S.U1] > min_thrust_N:
        return FL_SINGULAR_THRUST
    if not abs(tr.cf) > min_cos:
        return FL_SINGULAR_ROLL
    if not abs(tr.ct) > min_cos:
        return FL_SINGULAR_PITCH
    return FL_OK


@njit(cache=True, error_model="numpy")
def singularity(x: np.ndarray, min_thrust_N: float, min_cos: float) -> int:
    """Singularity guard (E4): ``det J~ = U1^2 d l^2 cos(phi) / (Ix Iy Iz m^3 cos(theta))``.

    Returns FL_OK, or FL_SINGULAR_THRUST when U1 <= ``min_thrust_N`` (N), FL_SINGULAR_ROLL when
    |cos phi| <= ``min_cos``, FL_SINGULAR_PITCH when |cos theta| <= ``min_cos``.
    """
    tr = attitude_trig(x[S.PHI], x[S.THETA], x[S.PSI])
    return singularity_trig(x, tr, min_thrust_N, min_cos)


@njit(cache=True, error_model="numpy", inline="always")
def linearizing_inputs_trig(
    x: np.ndarray, tr: Trig, v1: float, v2: float, v3: float, v4: float, vp
) -> tuple:
    """``linearizing_inputs``: (U1~ (N/s^2), U2, U3, U4 (N)) for the desired snap v1..v3
    (m/s^4) and yaw acceleration v4 (rad/s^2), with the attitude's trigonometry ``tr`` already
    computed."""
    m, l = vp.mass_kg, vp.arm_length_m
    Ix, Iy, Iz = vp.inertia_x_kg_m2, vp.inertia_y_kg_m2, vp.inertia_z_kg_m2
    p, q, r = x[S.P], x[S.Q], x[S.R]
    U1, eta = x[S.U1], x[S.ETA]
    R = rotation_from_trig(tr)
    # w = m R^T v
    w1 = m * (R[0] * v1 + R[3] * v2 + R[6] * v3)
    w2 = m * (R[1] * v1 + R[4] * v2 + R[7] * v3)
    w3 = m * (R[2] * v1 + R[5] * v2 + R[8] * v3)
    a_p, a_q, a_r = model_terms(x, vp)

    Ut1 = w3 + (p * p + q * q) * U1
    q_dot = (w1 - 2.0 * q * eta - r * p * U1) / U1
    p_dot = -(w2 - r * q * U1 + 2.0 * p * eta) / U1
    U3 = (q_dot - a_q) * Iy / l
    U2 = (p_dot - a_p) * Ix / l

    # yaw: psi'' = (phi_dot theta_dot + s(phi) q_dot + c(phi) r_dot)/c(theta)
    #              + psi_dot theta_dot tan(theta), solved for r_dot
    phi_dot, theta_dot, psi_dot = euler_rates_from_trig(tr, p, q, r)
    r_dot = (
        (v4 - psi_dot * theta_dot * tr.tt) * tr.ct - phi_dot * theta_dot - tr.sf * q_dot
    ) / tr.cf
    U4 = (r_dot - a_r) * Iz / vp.yaw_moment_coeff_m
    return Ut1, U2, U3, U4


@njit(cache=True, error_model="numpy")
def linearizing_inputs(x: np.ndarray, v1: float, v2: float, v3: float, v4: float, vp) -> tuple:
    """Eq. (13) in closed form: the inputs (U1~ (N/s^2), U2, U3, U4 (N)) giving
    ``x^(4) = v1, y^(4) = v2, z^(4) = v3`` (m/s^4) and ``psi'' = v4`` (rad/s^2).

    Undefined at the singularities: check ``singularity`` first.
    """
    tr = attitude_trig(x[S.PHI], x[S.THETA], x[S.PSI])
    return linearizing_inputs_trig(x, tr, v1, v2, v3, v4, vp)


@njit(cache=True, error_model="numpy")
def highest_output_derivatives(
    x: np.ndarray, Ut1: float, U2: float, U3: float, U4: float, vp
) -> tuple:
    """Forward map of the drag-free extended model: (x^(4), y^(4), z^(4)) in m/s^4 and psi''
    (rad/s^2) produced by the inputs (U1~, U2, U3, U4). It is affine in the inputs:
    ``l(x) + J~(x) u~`` of eq. (9); ``linearizing_inputs`` inverts it.
    """
    m, l = vp.mass_kg, vp.arm_length_m
    Ix, Iy, Iz = vp.inertia_x_kg_m2, vp.inertia_y_kg_m2, vp.inertia_z_kg_m2
    p, q, r = x[S.P], x[S.Q], x[S.R]
    U1, eta = x[S.U1], x[S.ETA]
    tr = attitude_trig(x[S.PHI], x[S.THETA], x[S.PSI])
    a_p, a_q, a_r = model_terms(x, vp)
    p_dot = a_p + l / Ix * U2
    q_dot = a_q + l / Iy * U3
    r_dot = a_r + vp.yaw_moment_coeff_m / Iz * U4
    s0, s1, s2 = q * U1, -p * U1, eta
    # body-frame m R^T snap = w x s + ds/dt
    b0 = q * s2 - r * s1 + q_dot * U1 + q * eta
    b1 = r * s0 - p * s2 - p_dot * U1 - p * eta
    b2 = p * s1 - q * s0 + Ut1
    R = rotation_from_trig(tr)
    snap_x = (R[0] * b0 + R[1] * b1 + R[2] * b2) / m
    snap_y = (R[3] * b0 + R[4] * b1 + R[5] * b2) / m
    snap_z = (R[6] * b0 + R[7] * b1 + R[8] * b2) / m
    phi_dot, theta_dot, psi_dot = euler_rates_from_trig(tr, p, q, r)
    psi_ddot = (phi_dot * theta_dot + tr.sf * q_dot + tr.cf * r_dot) / tr.ct + (
        psi_dot * theta_dot * tr.tt
    )
    return snap_x, snap_y, snap_z, psi_ddot


def decoupling_matrix(x: np.ndarray, vp) -> tuple[np.ndarray, np.ndarray]:
    """``(J~ (4x4), l (4,))`` of eq. (9) for the extended system at state ``x``.

    Rows: x^(4), y^(4), z^(4) (m/s^4), psi'' (rad/s^2); columns: U1~, U2, U3, U4. From the
    affine forward map (no differencing): each column is the response to one input, scaled so
    that its effect is of order one (the yaw input acts through d/Iz ~ 1e-6).
    """
    drift = np.array(highest_output_derivatives(x, 0.0, 0.0, 0.0, 0.0, vp))
    scale = (
        vp.mass_kg,
        vp.inertia_x_kg_m2 / vp.arm_length_m,
        vp.inertia_y_kg_m2 / vp.arm_length_m,
        vp.inertia_z_kg_m2 / vp.yaw_moment_coeff_m,
    )
    J = np.empty((4, 4))
    for k in range(4):
        u = [0.0, 0.0, 0.0, 0.0]
        u[k] = scale[k]
        J[:, k] = (
            np.array(highest_output_derivatives(x, u[0], u[1], u[2], u[3], vp)) - drift
        ) / scale[k]
    return J, drift


def determinant_formula(x: np.ndarray, vp) -> float:
    """E4: ``det J~ = U1^2 d l^2 cos(phi) / (Ix Iy Iz m^3 cos(theta))`` (d = yaw_moment_coeff_m)
    for the extended state ``x`` (14,)."""
    inertia = vp.inertia_x_kg_m2 * vp.inertia_y_kg_m2 * vp.inertia_z_kg_m2
    return (
        x[S.U1] ** 2
        * vp.yaw_moment_coeff_m
        * vp.arm_length_m**2
        * math.cos(x[S.PHI])
        / (inertia * vp.mass_kg**3 * math.cos(x[S.THETA]))
    )
