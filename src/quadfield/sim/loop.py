"""The compiled closed loop: guidance -> feedback linearization -> plant, integrated by RK4.

The controller is evaluated at every RK4 stage, like the report's continuous Simulink model.
The plant and guidance are chosen by integer codes (see ``PLANT_*``, ``GUIDANCE_*``); the
branch is taken once per stage and costs nothing next to the arithmetic. Only output steps are
stored; metrics that need every step (clearance, rotor feasibility, goal time) are accumulated
in the loop.
"""

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from quadfield.control.feedback_linearization import (
    FL_OK,
    linearizing_inputs_trig,
    output_derivatives_trig,
    singularity_trig,
)
from quadfield.control.references import evaluate_reference
from quadfield.model import state as S
from quadfield.model.allocation import forces_from_inputs
from quadfield.model.dynamics import plant_derivative_trig
from quadfield.model.flatness import extended_state_from_flat
from quadfield.model.frames import attitude_trig, wrap_angle
from quadfield.navigation.potential import field_command
from quadfield.sim import signals as G
from quadfield.sim.integrators import axpy, rk4_combine
from quadfield.world.obstacles import nearest_obstacle

PLANT_MODEL = 0
PLANT_CHAIN = 1
GUIDANCE_FIELD = 0
GUIDANCE_TRACKING = 1

STATUS_COMPLETED = 0
STATUS_COLLIDED = 1
STATUS_SINGULAR = 2
STATUS_DIVERGED = 3
STATUS_TRAPPED = 4
STATUS_NAMES = ("completed", "collided", "singular", "diverged", "trapped")


class LoopConfig(NamedTuple):
    """Settings of one closed-loop run (all SI)."""

    plant: int
    """PLANT_MODEL (eq. 4 + FL) or PLANT_CHAIN (ideal integrator chains)."""
    guidance: int
    """GUIDANCE_FIELD (potential field, eqs. 32–33) or GUIDANCE_TRACKING (eqs. 18–21)."""
    dt_s: float
    """Integration step (s)."""
    n_steps: int
    """Number of integration steps; the run lasts n_steps * dt_s."""
    output_every: int
    """Store one row every this many steps."""
    min_thrust_N: float
    """Singularity guard on U1 (N)."""
    min_cos: float
    """Singularity guard on |cos(phi)| and |cos(theta)|."""
    goal_tolerance_m: float
    """Position tolerance for time_to_goal_s (m)."""
    goal_yaw_tolerance_rad: float
    """Yaw tolerance for time_to_goal_s and yaw_settle_time_s (rad)."""
    divergence_m: float
    """A position farther than this from the origin stops the run as diverged (m)."""


@njit(cache=True, error_model="numpy")
def _outputs_from_chain(xs: np.ndarray, outs: np.ndarray) -> None:
    for i in range(3):
        for k in range(4):
            outs[i, k] = xs[S.C_POS + 3 * k + i]
    outs[3, 0] = xs[S.C_PSI]
    outs[3, 1] = xs[S.C_PSI_DOT]
    outs[3, 2] = 0.0
    outs[3, 3] = 0.0


@njit(cache=True, error_model="numpy")
def _tracking_command(t, outs, ref, gains_c, refbuf) -> tuple:
    """Eq. (21): v_i = y_id^(r) + sum_j c_j e_i^(j), e = y_d - y."""
    evaluate_reference(ref.kind, ref.breaks_s, ref.coeffs, ref.circle, t, refbuf)
    v = np.empty(4)
    for i in range(3):
        acc = refbuf[i, 4]
        for j in range(4):
            acc += gains_c[i, j] * (refbuf[i, j] - outs[i, j])
        v[i] = acc
    e_psi = wrap_angle(refbuf[3, 0] - outs[3, 0])
    v[3] = refbuf[3, 2] + gains_c[3, 0] * e_psi + gains_c[3, 1] * (refbuf[3, 1] - outs[3, 1])
    return v[0], v[1], v[2], v[3]


@njit(cache=True, error_model="numpy", inline="always")
def closed_loop_rhs(
    t, xs, cfg, vp, gains, goal, kinds, data, ref, gains_c, outs, refbuf, xm, out, want_inputs
):
    """d/dt of the 14 closed-loop states into ``out``.

    Returns (fl_status, rho (m), U1~ (N/s^2), U2, U3, U4 (N)). Scratch arrays: ``outs``
    (4, 4), ``refbuf`` (4, 5), ``xm`` (14,); after the call ``outs`` holds the outputs and,
    when ``want_inputs``, ``xm`` the model view of the state (for the chain plant
    reconstructed by flatness) and the inputs are returned. The model plant always computes
    them; the chain plant needs them only to show them.
    """
    if cfg.plant == PLANT_MODEL:
        tr = attitude_trig(xs[S.PHI], xs[S.THETA], xs[S.PSI])
        output_derivatives_trig(xs, tr, vp, outs)
    else:
        _outputs_from_chain(xs, outs)

    if cfg.guidance == GUIDANCE_FIELD:
        v1, v2, v3, v4, rho = field_command(outs, goal, kinds, data, gains)
    else:
        v1, v2, v3, v4 = _tracking_command(t, outs, ref, gains_c, refbuf)
        _, d, _, _, _ = nearest_obstacle(kinds, data, outs[0, 0], outs[1, 0], outs[2, 0])
        rho = d - gains.radius_m

    status, Ut1, U2, U3, U4 = FL_OK, 0.0, 0.0, 0.0, 0.0
    if cfg.plant == PLANT_MODEL:
        status = singularity_trig(xs, tr, cfg.min_thrust_N, cfg.min_cos)
        if status != FL_OK:
            out[:] = 0.0
            return status, rho, 0.0, 0.0, 0.0, 0.0
        Ut1, U2, U3, U4 = linearizing_inputs_trig(xs, tr, v1, v2, v3, v4, vp)
        plant_derivative_trig(xs, tr, xs[S.U1], U2, U3, U4, vp, out)
        out[S.U1] = xs[S.ETA]
        out[S.ETA] = Ut1
        if want_inputs:
            for i in range(S.N_EXTENDED):
                xm[i] = xs[i]
    else:
        for i in range(9):
            out[S.C_POS + i] = xs[S.C_VEL + i]
        out[S.C_JERK + 0] = v1
        out[S.C_JERK + 1] = v2
        out[S.C_JERK + 2] = v3
        out[S.C_PSI] = xs[S.C_PSI_DOT]
        out[S.C_PSI_DOT] = v4
        if want_inputs:
            for i in range(3):
                xm[i] = xs[i]
            extended_state_from_flat(
                xs[S.C_VEL : S.C_VEL + 3],
                xs[S.C_ACC : S.C_ACC + 3],
                xs[S.C_JERK : S.C_JERK + 3],
                xs[S.C_PSI],
                xs[S.C_PSI_DOT],
                vp,
                xm,
            )
            trm = attitude_trig(xm[S.PHI], xm[S.THETA], xm[S.PSI])
            Ut1, U2, U3, U4 = linearizing_inputs_trig(xm, trm, v1, v2, v3, v4, vp)
    return status, rho, Ut1, U2, U3, U4


@njit(cache=True, error_model="numpy")
def _record(rows, n, t, xm, rho, Ut1, U2, U3, U4) -> None:
    row = rows[n]
    row[G.COL_T] = t
    for i in range(S.N_EXTENDED):
        row[G.COL_STATE + i] = xm[i]
    row[G.COL_U2] = U2
    row[G.COL_U3] = U3
    row[G.COL_U4] = U4
    row[G.COL_RHO] = rho
    F1, F2, F3, F4 = forces_from_inputs(xm[S.U1], U2, U3, U4)
    row[G.COL_F + 0] = F1
    row[G.COL_F + 1] = F2
    row[G.COL_F + 2] = F3
    row[G.COL_F + 3] = F4
    row[G.COL_UT1] = Ut1


@njit(cache=True, error_model="numpy", inline="always")
def _norm3(a: float, b: float, c: float) -> float:
    return math.sqrt(a * a + b * b + c * c)


@njit(cache=True, error_model="numpy", inline="always")
def _accumulate(metrics, t, dt, x, xm, outs, rho, U2, U3, U4, goal, cfg, last) -> None:
    """Update the in-loop metrics (``signals.M_*``) with the state at a step start."""
    metrics[G.M_STEPS] += 1
    if rho < metrics[G.M_MIN_RHO]:
        metrics[G.M_MIN_RHO] = rho
    if rho <= 0.0 and math.isnan(metrics[G.M_COLLISION_T]):
        metrics[G.M_COLLISION_T] = t
    U1 = xm[S.U1]
    metrics[G.M_THRUST_MIN] = min(metrics[G.M_THRUST_MIN], U1)
    metrics[G.M_THRUST_MAX] = max(metrics[G.M_THRUST_MAX], U1)
    F1, F2, F3, F4 = forces_from_inputs(U1, U2, U3, U4)
    f_min = min(min(F1, F2), min(F3, F4))
    metrics[G.M_MIN_ROTOR_F] = min(metrics[G.M_MIN_ROTOR_F], f_min)
    if f_min < 0.0:
        metrics[G.M_INFEASIBLE_STEPS] += 1
    metrics[G.M_MAX_ROLL] = max(metrics[G.M_MAX_ROLL], abs(xm[S.PHI]))
    metrics[G.M_MAX_PITCH] = max(metrics[G.M_MAX_PITCH], abs(xm[S.THETA]))
    speed = _norm3(xm[S.VX], xm[S.VY], xm[S.VZ])
    metrics[G.M_MAX_SPEED] = max(metrics[G.M_MAX_SPEED], speed)
    dist = _norm3(x[0] - goal[0], x[1] - goal[1], x[2] - goal[2])
    yaw_err = abs(wrap_angle(xm[S.PSI] - goal[3]))
    if yaw_err <= cfg.goal_yaw_tolerance_rad:
        if math.isnan(metrics[G.M_T_YAW]):
            metrics[G.M_T_YAW] = t
        if dist <= cfg.goal_tolerance_m and math.isnan(metrics[G.M_T_GOAL]):
            metrics[G.M_T_GOAL] = t
    if not last:
        jerk_sq = outs[0, 3] * outs[0, 3] + outs[1, 3] * outs[1, 3] + outs[2, 3] * outs[2, 3]
        metrics[G.M_JERK_SQ] += jerk_sq * dt


@njit(cache=True, error_model="numpy")
def run_loop(x0, cfg, vp, gains, goal, kinds, data, ref, gains_c, rows, metrics) -> tuple:
    """Integrate the closed loop from ``x0`` (14,) for ``cfg.n_steps`` RK4 steps.

    Fills ``rows`` (n_out, N_COLUMNS) with one row per output step and ``metrics``
    (N_METRICS,) with the in-loop accumulators. Returns (rows written, status code, end time s).
    A singularity or divergence stops the run at once.
    """
    n = x0.shape[0]
    x = x0.copy()
    xn = np.empty(n)
    stage_x = np.empty(n)
    k1, k2, k3, k4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    outs, refbuf, xm = np.zeros((4, 4)), np.zeros((4, 5)), np.zeros(S.N_EXTENDED)
    dt = cfg.dt_s

    metrics[:] = 0.0
    metrics[G.M_MIN_RHO] = np.inf
    metrics[G.M_COLLISION_T] = np.nan
    metrics[G.M_THRUST_MIN] = np.inf
    metrics[G.M_THRUST_MAX] = -np.inf
    metrics[G.M_MIN_ROTOR_F] = np.inf
    metrics[G.M_T_GOAL] = np.nan
    metrics[G.M_T_YAW] = np.nan

    status = STATUS_COMPLETED
    n_rows = 0
    t = 0.0
    stage = 0
    k = 0
    # One call site for the closed loop (compiled once): four RK4 stages per step, the
    # controller evaluated at each like a continuous-time model.
    while True:
        t = k * dt
        if stage == 0:
            ts, kout = t, k1
            for i in range(n):
                stage_x[i] = x[i]
        elif stage == 1:
            ts, kout = t + 0.5 * dt, k2
            axpy(x, 0.5 * dt, k1, stage_x)
        elif stage == 2:
            ts, kout = t + 0.5 * dt, k3
            axpy(x, 0.5 * dt, k2, stage_x)
        else:
            ts, kout = t + dt, k4
            axpy(x, dt, k3, stage_x)
        st, rho, Ut1, U2, U3, U4 = closed_loop_rhs(
            ts,
            stage_x,
            cfg,
            vp,
            gains,
            goal,
            kinds,
            data,
            ref,
            gains_c,
            outs,
            refbuf,
            xm,
            kout,
            stage == 0,
        )
        last = k == cfg.n_steps
        if stage == 0:
            if k % cfg.output_every == 0 and n_rows < rows.shape[0]:
                _record(rows, n_rows, t, xm, rho, Ut1, U2, U3, U4)
                n_rows += 1
            if st == FL_OK:
                _accumulate(metrics, t, dt, x, xm, outs, rho, U2, U3, U4, goal, cfg, last)
        if st != FL_OK:
            status = STATUS_SINGULAR
            break
        if last:
            break
        if stage < 3:
            stage += 1
            continue
        stage = 0
        rk4_combine(x, dt, k1, k2, k3, k4, xn)
        finite = True
        for i in range(n):
            if not math.isfinite(xn[i]):
                finite = False
        if not finite or _norm3(xn[0], xn[1], xn[2]) > cfg.divergence_m:
            status = STATUS_DIVERGED
            t = (k + 1) * dt
            break
        metrics[G.M_PATH] += _norm3(xn[0] - x[0], xn[1] - x[1], xn[2] - x[2])
        for i in range(n):
            x[i] = xn[i]
        k += 1
    if status == STATUS_COMPLETED and not math.isnan(metrics[G.M_COLLISION_T]):
        status = STATUS_COLLIDED
    return n_rows, status, t
