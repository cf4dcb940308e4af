"""The compiled closed loop: guidance -> feedback linearization -> plant, integrated by RK4.

The controller is evaluated at every RK4 stage, like the report's continuous Simulink model.
The right-hand side is assembled once from a plant stage and a guidance stage
(``assemble_rhs``): the loop takes them as marker records (``ModelPlant`` / ``ChainPlant``,
``FieldGuidance`` / ``TrackingGuidance``) whose types pick the stages at compile time, so the
compiled loop holds no run-time branch on options and each pair compiles once. The stages
take the run's constant inputs as one record (``LoopInputs``) and its work arrays as another
(``Scratch``); every array in them is a borrowed view (``sim.borrow``), so passing them
through the inlined stages counts no references. Only output steps are stored; metrics that
need every step (clearance, rotor feasibility, goal time) are accumulated in the loop.
"""

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit, types
from numba.core import errors
from numba.extending import overload

from quadfield.control.feedback_linearization import (
    FL_OK,
    linearizing_inputs_trig,
    output_derivatives_trig,
    singularity_trig,
)
from quadfield.control.references import Reference, evaluate_reference
from quadfield.model import state as S
from quadfield.model.allocation import forces_from_inputs
from quadfield.model.dynamics import plant_derivative_trig
from quadfield.model.flatness import extended_state_from_flat
from quadfield.model.frames import attitude_trig, wrap_angle
from quadfield.navigation.potential import field_command, field_command_from, khatib_magnitude
from quadfield.sensors.laser import nearest_return, scan, seed_random
from quadfield.sim import signals as G
from quadfield.sim.borrow import borrowed, keep_alive
from quadfield.sim.integrators import rk4_combine, rk4_stage_offset, rk4_stage_state
from quadfield.world.shapes import nearest

PLANT_MODEL = 0
PLANT_CHAIN = 1
GUIDANCE_FIELD = 0
GUIDANCE_TRACKING = 1
GUIDANCE_LASER_FIELD = 2

STATUS_COMPLETED = 0
STATUS_COLLIDED = 1
STATUS_SINGULAR = 2
STATUS_DIVERGED = 3
STATUS_TRAPPED = 4
STATUS_NAMES = ("completed", "collided", "singular", "diverged", "trapped")


class LoopConfig(NamedTuple):
    """Settings of one closed-loop run (all SI)."""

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


class LoopInputs(NamedTuple):
    """What every stage of a run reads and never changes (built once by ``run_loop``)."""

    cfg: LoopConfig
    """Step, guards and tolerances."""
    vp: Any
    """VehicleParams of the vehicle."""
    gains: Any
    """FieldGains of the potential field (its radius r is also the clearance's)."""
    goal: tuple
    """(x, y, z (m), psi (rad)), a tuple: a value, nothing to count."""
    kinds: np.ndarray
    """(n,) obstacle kind codes (see ``world.shapes``)."""
    data: np.ndarray
    """(n, 16) obstacle rows (m)."""
    ref: Reference
    """The tracking reference (unused by the field guidances)."""
    gains_c: np.ndarray
    """(4, 4) tracking gains c_j per output (eq. 21)."""


class Scratch(NamedTuple):
    """Work arrays a stage writes (views of the loop's one buffer)."""

    outs: np.ndarray
    """(4, 4) outputs x, y, z, psi and their derivatives 0..3 (SI)."""
    refbuf: np.ndarray
    """(4, 5) the reference and its derivatives 0..4 (SI)."""
    sense: np.ndarray
    """(4,) the held scan estimate: rho_real (m), unit gradient (3)."""
    xm: np.ndarray
    """(14,) the model view of the state (the chain plant's by flatness)."""


class Laser(NamedTuple):
    """The scanner of a laser run: ray layout, settings and buffers."""

    dirs_B: np.ndarray
    """(n_rays, 3) unit ray directions in the body frame."""
    lp: Any
    """LaserParams."""
    ranges: np.ndarray
    """(n_rays,) the last scan's ranges (m)."""
    scan_log: np.ndarray
    """(k, 7 + n_rays) kept scans: t (s), x, y, z (m), phi, theta, psi (rad), ranges (m)."""


@njit(cache=True, error_model="numpy")
def _outputs_from_chain(xs: np.ndarray, outs: np.ndarray) -> None:
    for i in range(3):
        for k in range(4):
            outs[i, k] = xs[S.C_POS + 3 * k + i]
    outs[3, 0] = xs[S.C_PSI]
    outs[3, 1] = xs[S.C_PSI_DOT]
    outs[3, 2] = 0.0
    outs[3, 3] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _tracking_axis(i, outs, gains_c, refbuf) -> float:
    """Eq. (21) for position axis i: the reference snap plus the weighted errors (m/s^4)."""
    acc = refbuf[i, 4]
    for j in range(4):
        acc += gains_c[i, j] * (refbuf[i, j] - outs[i, j])
    return acc


@njit(cache=True, error_model="numpy")
def _tracking_command(t, outs, ref, gains_c, refbuf) -> tuple:
    """Eq. (21): v_i = y_id^(r) + sum_j c_j e_i^(j), e = y_d - y."""
    evaluate_reference(ref.kind, ref.breaks_s, ref.coeffs, ref.circle, t, refbuf)
    v1 = _tracking_axis(0, outs, gains_c, refbuf)
    v2 = _tracking_axis(1, outs, gains_c, refbuf)
    v3 = _tracking_axis(2, outs, gains_c, refbuf)
    e_psi = wrap_angle(refbuf[3, 0] - outs[3, 0])
    v4 = refbuf[3, 2] + gains_c[3, 0] * e_psi + gains_c[3, 1] * (refbuf[3, 1] - outs[3, 1])
    return v1, v2, v3, v4


class ModelPlant(NamedTuple):
    """Marker: the model plant (eq. 4 under feedback linearization)."""

    code: int = PLANT_MODEL


class ChainPlant(NamedTuple):
    """Marker: the chain plant (ideal integrators x^(4) = v, psi'' = v4)."""

    code: int = PLANT_CHAIN


class FieldGuidance(NamedTuple):
    """Marker: potential-field guidance (eqs. 32–33)."""

    code: int = GUIDANCE_FIELD


class TrackingGuidance(NamedTuple):
    """Marker: tracking guidance (eq. 21)."""

    code: int = GUIDANCE_TRACKING


class LaserFieldGuidance(NamedTuple):
    """Marker: potential-field guidance fed by the laser scanner's last scan (held between
    scans) instead of the exact distance."""

    code: int = GUIDANCE_LASER_FIELD


GUIDANCES = (FieldGuidance, TrackingGuidance, LaserFieldGuidance)
PLANT_MARKERS = (ModelPlant, ChainPlant)


@njit(cache=True, error_model="numpy", inline="always")
def field_guidance(t, outs, inp, scr, want) -> tuple:
    """Potential-field guidance, eqs. (32)–(33), exact sensing: (v1, v2, v3 (m/s^4), v4
    (rad/s^2), rho (m), rho as sensed (m) = rho). ``outs`` (4, 4): the outputs."""
    v1, v2, v3, v4, rho = field_command(outs, inp.goal, inp.kinds, inp.data, inp.gains)
    return v1, v2, v3, v4, rho, rho


@njit(cache=True, error_model="numpy", inline="always")
def tracking_guidance(t, outs, inp, scr, want) -> tuple:
    """Tracking guidance, eq. (21), and the clearance: (v1, v2, v3, v4, rho (m), rho (m))."""
    v1, v2, v3, v4 = _tracking_command(t, outs, inp.ref, inp.gains_c, scr.refbuf)
    _, d, _, _, _ = nearest(inp.kinds, inp.data, outs[0, 0], outs[1, 0], outs[2, 0])
    return v1, v2, v3, v4, d - inp.gains.radius_m, d - inp.gains.radius_m


@njit(cache=True, error_model="numpy", inline="always")
def laser_field_guidance(t, outs, inp, scr, want) -> tuple:
    """Potential-field guidance fed by the held scan ``scr.sense`` = [rho_real (m), grad (3)]:
    (v1, v2, v3 (m/s^4), v4 (rad/s^2), true rho (m), sensed rho (m)). The true rho is only
    needed where it is recorded (``want``); elsewhere it is not computed (NaN)."""
    sense, gains = scr.sense, inp.gains
    rho_est = sense[0] - gains.radius_m
    mag = khatib_magnitude(rho_est, gains)
    v1, v2, v3, v4 = field_command_from(
        outs, inp.goal, gains, mag * sense[1], mag * sense[2], mag * sense[3]
    )
    rho = np.nan
    if want:
        rho = nearest(inp.kinds, inp.data, outs[0, 0], outs[1, 0], outs[2, 0])[1] - gains.radius_m
    return v1, v2, v3, v4, rho, rho_est


@njit(cache=True, error_model="numpy")
def _model_view_of_chain(xs, vp, xm) -> None:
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


def assemble_rhs(plant_code: int, guidance_code: int):
    """The closed-loop right-hand side for one plant and one guidance, assembled once.

    Returns ``rhs(plant, guidance, t, xs, inp, scr, out, want_inputs) -> (fl_status, rho (m),
    rho as sensed (m), U1~ (N/s^2), U2, U3, U4 (N))`` writing d/dt of the 14 states ``xs``
    into ``out``; ``inp`` is the run's LoopInputs, ``scr`` its Scratch: ``scr.outs`` receives
    the outputs and their derivatives; with ``want_inputs`` ``scr.xm`` receives the model view
    of the state (for the chain plant reconstructed by flatness) and the inputs are computed
    (the chain needs them only to show them).
    """
    guide = (field_guidance, tracking_guidance, laser_field_guidance)[guidance_code]
    if plant_code == PLANT_MODEL:

        def model_rhs(plant, guidance, t, xs, inp, scr, out, want_inputs):
            vp, cfg, outs = inp.vp, inp.cfg, scr.outs
            tr = attitude_trig(xs[S.PHI], xs[S.THETA], xs[S.PSI])
            output_derivatives_trig(xs, tr, vp, outs)
            v1, v2, v3, v4, rho, rho_est = guide(t, outs, inp, scr, want_inputs)
            status = singularity_trig(xs, tr, cfg.min_thrust_N, cfg.min_cos)
            if status != FL_OK:
                for i in range(S.N_EXTENDED):
                    out[i] = 0.0
                return status, rho, rho_est, 0.0, 0.0, 0.0, 0.0
            Ut1, U2, U3, U4 = linearizing_inputs_trig(xs, tr, v1, v2, v3, v4, vp)
            plant_derivative_trig(xs, tr, xs[S.U1], U2, U3, U4, vp, out)
            out[S.U1] = xs[S.ETA]
            out[S.ETA] = Ut1
            if want_inputs:
                xm = scr.xm
                for i in range(S.N_EXTENDED):
                    xm[i] = xs[i]
            return status, rho, rho_est, Ut1, U2, U3, U4

        return model_rhs

    def chain_rhs(plant, guidance, t, xs, inp, scr, out, want_inputs):
        outs = scr.outs
        _outputs_from_chain(xs, outs)
        v1, v2, v3, v4, rho, rho_est = guide(t, outs, inp, scr, want_inputs)
        for i in range(9):
            out[S.C_POS + i] = xs[S.C_VEL + i]
        out[S.C_JERK + 0] = v1
        out[S.C_JERK + 1] = v2
        out[S.C_JERK + 2] = v3
        out[S.C_PSI] = xs[S.C_PSI_DOT]
        out[S.C_PSI_DOT] = v4
        Ut1, U2, U3, U4 = 0.0, 0.0, 0.0, 0.0
        if want_inputs:
            xm = scr.xm
            _model_view_of_chain(xs, inp.vp, xm)
            trm = attitude_trig(xm[S.PHI], xm[S.THETA], xm[S.PSI])
            Ut1, U2, U3, U4 = linearizing_inputs_trig(xm, trm, v1, v2, v3, v4, inp.vp)
        return FL_OK, rho, rho_est, Ut1, U2, U3, U4

    return chain_rhs


def closed_loop_rhs(plant, guidance, t, xs, inp, scr, out, want_inputs):
    """d/dt of the 14 closed-loop states, shape (14,), for the ``plant`` and ``guidance``
    markers (see ``assemble_rhs``); compiled code resolves the pair at compile time."""
    rhs = assemble_rhs(plant.code, guidance.code)
    return rhs(plant, guidance, t, xs, inp, scr, out, want_inputs)


def _marker_code(typ, classes):
    for cls in classes:
        if isinstance(typ, types.BaseNamedTuple) and typ.instance_class is cls:
            return cls._field_defaults["code"]
    raise errors.TypingError(
        f"closed_loop_rhs: {typ} is not one of {[c.__name__ for c in classes]}"
    )


@overload(closed_loop_rhs, inline="always")
def _closed_loop_rhs_compiled(plant, guidance, t, xs, inp, scr, out, want_inputs):
    return assemble_rhs(
        _marker_code(plant, PLANT_MARKERS),
        _marker_code(guidance, GUIDANCES),
    )


@njit(cache=True, error_model="numpy")
def _scan_step(k, x, xm, kinds, data, laser, sense, n_scans) -> int:
    """One scan at step ``k`` from position x[:3] and the attitude in ``xm``: the estimate into
    ``sense``, the scan into ``laser.scan_log`` when it is one to keep. Returns the scans
    logged. Not inlined: it runs only every ``laser.lp.scan_every`` steps."""
    lp, ranges, scan_log = laser.lp, laser.ranges, laser.scan_log
    tr = attitude_trig(xm[S.PHI], xm[S.THETA], xm[S.PSI])
    scan(x[0], x[1], x[2], tr, laser.dirs_B, kinds, data, lp, ranges)
    rho_real, gx, gy, gz = nearest_return(ranges, laser.dirs_B, tr, lp)
    sense[0], sense[1], sense[2], sense[3] = rho_real, gx, gy, gz
    scan_index = k // lp.scan_every
    if scan_index % lp.keep_every == 0:
        slot = scan_index // lp.keep_every
        if slot < scan_log.shape[0]:
            scan_log[slot, 0] = k * lp.dt_s
            for i in range(3):
                scan_log[slot, 1 + i] = x[i]
                scan_log[slot, 4 + i] = xm[S.PHI + i]
            for j in range(ranges.shape[0]):
                scan_log[slot, 7 + j] = ranges[j]
            n_scans = slot + 1
    return n_scans


def _sensing_update_laser(plant_code: int):
    """The laser stage for one plant: scan when due, hold the estimate in ``scr.sense``."""

    def update(plant, guidance, k, x, inp, scr, laser, n_scans):
        if k == 0:
            seed_random(laser.lp.seed)
        if k % laser.lp.scan_every != 0:
            return n_scans
        xm = scr.xm
        if plant_code == PLANT_MODEL:
            for i in range(S.N_EXTENDED):
                xm[i] = x[i]
        else:
            _model_view_of_chain(x, inp.vp, xm)
        return _scan_step(k, x, xm, inp.kinds, inp.data, laser, scr.sense, n_scans)

    return update


def _sensing_update_none(plant, guidance, k, x, inp, scr, laser, n_scans):
    return n_scans


def update_sensing(plant, guidance, k, x, inp, scr, laser, n_scans):
    """The sensing stage at the start of step ``k``: with laser guidance, every
    ``laser.lp.scan_every`` steps a scan from the current pose into ``laser.ranges``
    (n_rays,), its estimate [rho_real (m), grad (3)] into ``scr.sense`` (4,), and every
    ``lp.keep_every``-th scan into ``laser.scan_log`` (rows [t (s), x, y, z (m), phi, theta,
    psi (rad), ranges (m)...]). Returns the number of logged scans. Nothing for exact sensing."""
    if guidance.code != GUIDANCE_LASER_FIELD:
        return n_scans
    impl = _sensing_update_laser(plant.code)
    return impl(plant, guidance, k, x, inp, scr, laser, n_scans)


@overload(update_sensing, inline="always")
def _update_sensing_compiled(plant, guidance, k, x, inp, scr, laser, n_scans):
    if _marker_code(guidance, GUIDANCES) != GUIDANCE_LASER_FIELD:
        return _sensing_update_none
    return _sensing_update_laser(_marker_code(plant, PLANT_MARKERS))


@njit(cache=True, error_model="numpy")
def _record(rows, n, t, xm, rho, rho_est, Ut1, U2, U3, U4) -> None:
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
    row[G.COL_RHO_EST] = rho_est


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
def run_loop(
    plant,
    guidance,
    x0,
    cfg,
    vp,
    gains,
    goal,
    kinds,
    data,
    ref,
    gains_c,
    rows,
    metrics,
    dirs_B,
    lp,
    scan_log,
) -> tuple:
    """Integrate the closed loop of the ``plant`` and ``guidance`` stages (marker records) from
    ``x0`` (14,) for ``cfg.n_steps`` RK4 steps; ``goal`` is a 4-tuple (x, y, z (m), psi (rad)).

    Fills ``rows`` (n_out, N_COLUMNS) with one row per output step and ``metrics``
    (N_METRICS,) with the in-loop accumulators; with laser guidance scans along ``dirs_B``
    (n_rays, 3) with ``lp`` (LaserParams) and logs some in ``scan_log`` (see
    ``update_sensing``). Returns (rows written, status code, end time s, scans logged). A
    singularity or divergence stops the run at once.
    """
    n = x0.shape[0]
    n_rays = dirs_B.shape[0]
    # One buffer owns the scratch memory, kept alive to the end; the loop works on borrowed
    # views of it and of the arrays it was passed, so its stages count no references.
    work = np.zeros(8 * n + 16 + 20 + S.N_EXTENDED + 4 + n_rays)
    x = borrowed(work[0:n])
    xn = borrowed(work[n : 2 * n])
    stage_x = borrowed(work[2 * n : 3 * n])
    deriv = borrowed(work[3 * n : 4 * n])
    K = borrowed(work[4 * n : 8 * n].reshape((4, n)))  # the RK4 slopes k1..k4, one per row
    at = 8 * n
    outs = borrowed(work[at : at + 16].reshape((4, 4)))
    refbuf = borrowed(work[at + 16 : at + 36].reshape((4, 5)))
    at += 36
    xm = borrowed(work[at : at + S.N_EXTENDED])
    at += S.N_EXTENDED
    sense = borrowed(work[at : at + 4])  # held scan estimate: rho_real (m), grad (3)
    ranges = borrowed(work[at + 4 : at + 4 + n_rays])
    x[:] = x0
    sense[0] = np.inf
    rows, metrics = borrowed(rows), borrowed(metrics)
    ref = Reference(ref.kind, borrowed(ref.breaks_s), borrowed(ref.coeffs), borrowed(ref.circle))
    inp = LoopInputs(cfg, vp, gains, goal, borrowed(kinds), borrowed(data), ref, borrowed(gains_c))
    scr = Scratch(outs, refbuf, sense, xm)
    laser = Laser(borrowed(dirs_B), lp, ranges, borrowed(scan_log))
    n_scans = 0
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
            n_scans = update_sensing(plant, guidance, k, x, inp, scr, laser, n_scans)
        h = rk4_stage_offset(stage, dt)
        rk4_stage_state(x, h, K, stage, stage_x)
        st, rho, rho_est, Ut1, U2, U3, U4 = closed_loop_rhs(
            plant, guidance, t + h, stage_x, inp, scr, deriv, stage == 0
        )
        for i in range(n):
            K[stage, i] = deriv[i]
        last = k == cfg.n_steps
        if stage == 0:
            if k % cfg.output_every == 0 and n_rows < rows.shape[0]:
                _record(rows, n_rows, t, xm, rho, rho_est, Ut1, U2, U3, U4)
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
        rk4_combine(x, dt, K, xn)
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
    keep_alive(work)
    return n_rows, status, t, n_scans
