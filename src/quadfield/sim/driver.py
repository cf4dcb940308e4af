"""The driver of a continuous run: RK4 steps of the closed loop and the per-step hooks.

Each step: ``sample`` (a scan when one is due) -> one RK4 step of ``ClosedLoop`` (the
controller evaluated at every stage) -> ``log`` (a row every ``output_every`` steps) ->
``accumulate`` (the in-loop metrics) -> status and stop checks (a collision or an
implausible state decides the status and the run goes on; a singularity, a divergence or a
lack of progress stops it, without overriding an earlier collision). Only output steps are
stored, and only finite ones; metrics that need every step are accumulated here.

The loop runs in chunks of steps: its state between them (the plant and controller state,
the step, the status so far) lives in one ``carry`` array, so Python gets control back
between chunks (to honour Ctrl-C) and a chunked run is bit for bit the run in one piece.

This is the one module that borrows arrays (``sim.borrow``): the driver's inputs, outputs and
scratch are borrowed views, so the inlined stages count no references.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit, types
from numba.extending import overload

from quadfield.control.feedback_linearization import FL_OK
from quadfield.model import state as S
from quadfield.model.allocation import forces_from_inputs
from quadfield.model.frames import wrap_angle
from quadfield.sim import signals as G
from quadfield.sim.borrow import borrowed_view, keep_alive_now
from quadfield.sim.closed_loop import (
    R_D1,
    R_D2,
    R_D3,
    R_D4,
    R_FAIL_STATUS,
    R_FAIL_VALUE,
    R_RHO,
    R_RHO_EST,
    R_U1,
    R_U2,
    R_U3,
    R_U4,
    R_UT1,
    ClosedLoop,
    assemble,
    stage_classes,
    stage_classes_of_type,
)
from quadfield.sim.integrators import Rk4Work, rk4
from quadfield.sim.status import Reason, Status

_COMPLETED = int(Status.COMPLETED)
_COLLIDED = int(Status.COLLIDED)
_SINGULAR = int(Status.SINGULAR)
_DIVERGED = int(Status.DIVERGED)
_TRAPPED = int(Status.TRAPPED)
_IMPLAUSIBLE = int(Status.IMPLAUSIBLE)
_R_COLLISION = int(Reason.COLLISION)
_R_NONE = int(Reason.NONE)
_R_NOT_FINITE = int(Reason.NOT_FINITE)
_R_NO_PROGRESS = int(Reason.NO_PROGRESS)
_R_RATE = int(Reason.RATE)
_R_SPEED = int(Reason.SPEED)
_R_STOPPED_AWAY = int(Reason.STOPPED_AWAY)
_R_THRUST = int(Reason.THRUST)
_R_TILT = int(Reason.TILT)
_R_TOO_FAR = int(Reason.TOO_FAR)
_R_SPEED_DIVERGED = int(Reason.SPEED_DIVERGED)
_R_TILT_DIVERGED = int(Reason.TILT_DIVERGED)
_R_THRUST_DIVERGED = int(Reason.THRUST_DIVERGED)
_R_RATE_DIVERGED = int(Reason.RATE_DIVERGED)
_R_NOT_FINITE_OUTPUT = int(Reason.NOT_FINITE_OUTPUT)
_PLAUSIBILITY_CODES = (_R_SPEED, _R_TILT, _R_THRUST, _R_RATE)
_DIVERGENCE_CODES = (_R_SPEED_DIVERGED, _R_TILT_DIVERGED, _R_THRUST_DIVERGED, _R_RATE_DIVERGED)


class Outputs(NamedTuple):
    """What a run writes (allocated by the caller)."""

    rows: np.ndarray
    """(n_out, N_COLUMNS) one row per output step (``sim.signals``); a buffer shorter than
    the run is a ring holding the latest rows (row i in slot i % n_out)."""
    metrics: np.ndarray
    """(N_METRICS,) the in-loop accumulators (``signals.M_*``)."""
    scan_log: np.ndarray
    """(k, 7 + n_rays) kept scans: t (s), x, y, z (m), phi, theta, psi (rad), ranges (m)."""


# ---------------------------------------------------------------------------------------------
# borrowing every array of a record tree


def borrow_tree(value: Any) -> Any:
    """``value`` with every array in it (any shape, through nested records) borrowed
    (``sim.borrow``); other values unchanged. Called from Python it returns ``value`` itself."""
    return value


def _is_record(typ: Any) -> bool:
    return isinstance(typ, types.BaseNamedTuple)


def _borrow_impl(typ: Any) -> Any:
    if isinstance(typ, types.Array):
        return lambda value: borrowed_view(value)
    if _is_record(typ) and any(_holds_array(t) for t in typ.types):
        cls = typ.instance_class
        fields = ", ".join(
            f"borrow_tree(value[{i}])" if _holds_array(t) else f"value[{i}]"
            for i, t in enumerate(typ.types)
        )
        namespace = {"cls": cls, "borrow_tree": borrow_tree}
        exec(f"def impl(value):\n    return cls({fields})\n", namespace)
        return namespace["impl"]
    return lambda value: value


def _holds_array(typ: Any) -> bool:
    if isinstance(typ, types.Array):
        return True
    return _is_record(typ) and any(_holds_array(t) for t in typ.types)


@overload(borrow_tree, inline="always")
def _borrow_tree_compiled(value):  # type: ignore[no-untyped-def]
    return _borrow_impl(value)


# ---------------------------------------------------------------------------------------------
# the hooks


@njit(cache=True, error_model="numpy", inline="always")
def _norm3(a: float, b: float, c: float) -> float:
    return math.sqrt(a * a + b * b + c * c)


@njit(cache=True, error_model="numpy")
def _log(row, t, xm, rep, F1, F2, F3, F4) -> None:
    """One stored ``row`` (N_COLUMNS,): t (s), the model view ``xm`` (14,), the applied inputs,
    rho (m), the rotor forces F1..F4 (N), U1~ and rho as sensed."""
    row[G.COL_T] = t
    for i in range(S.N_EXTENDED):
        row[G.COL_STATE + i] = xm[i]
    row[G.COL_U2] = rep[R_U2]
    row[G.COL_U3] = rep[R_U3]
    row[G.COL_U4] = rep[R_U4]
    row[G.COL_RHO] = rep[R_RHO]
    row[G.COL_F + 0] = F1
    row[G.COL_F + 1] = F2
    row[G.COL_F + 2] = F3
    row[G.COL_F + 3] = F4
    row[G.COL_UT1] = rep[R_UT1]
    row[G.COL_RHO_EST] = rep[R_RHO_EST]


@njit(cache=True, error_model="numpy")
def demand_excess(cfg, D1: float, D2: float, D3: float, D4: float) -> float:
    """How far (N) the rotor forces of the demanded inputs D1..D4 (N, eq. 3 corrected) lie
    outside the vehicle's rotor range [``cfg.rotor_force_lo_N``, ``cfg.rotor_force_hi_N``]
    (an upper bound of 0: unlimited): 0 when the demand is feasible."""
    F1, F2, F3, F4 = forces_from_inputs(D1, D2, D3, D4)
    lo, hi = cfg.rotor_force_lo_N, cfg.rotor_force_hi_N
    f_lo, f_hi = min(min(F1, F2), min(F3, F4)), max(max(F1, F2), max(F3, F4))
    over = f_hi - hi if hi > 0.0 else 0.0
    return max(0.0, max(lo - f_lo, over))


@njit(cache=True, error_model="numpy", inline="always")
def _accumulate(metrics, t, dt, x, xm, outs, rho, f_min, excess, goal, cfg, last) -> float:
    """Update the in-loop metrics (``signals.M_*``) with the state at a step start (``excess``
    the demand's distance outside the rotor range, N); returns the distance to the goal (m)."""
    metrics[G.M_STEPS] += 1
    if excess > 0.0:
        metrics[G.M_SATURATED_STEPS] += 1
        metrics[G.M_MAX_EXCESS] = max(metrics[G.M_MAX_EXCESS], excess)
    if rho < metrics[G.M_MIN_RHO]:
        metrics[G.M_MIN_RHO] = rho
    if rho <= 0.0 and math.isnan(metrics[G.M_COLLISION_T]):
        metrics[G.M_COLLISION_T] = t
    U1 = xm[S.U1]
    metrics[G.M_THRUST_MIN] = min(metrics[G.M_THRUST_MIN], U1)
    metrics[G.M_THRUST_MAX] = max(metrics[G.M_THRUST_MAX], U1)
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
    return dist


@njit(cache=True, error_model="numpy", inline="always")
def _first_past(xm, thrust, speed_max, tilt_max, thrust_max, rate_max, codes) -> tuple:
    """The first of the speed (m/s), max(|roll|, |pitch|) (rad), ``thrust`` (N) and the largest
    body rate (rad/s) of the model view ``xm`` (14,) past its bound (a NaN counts as past):
    (its code from ``codes``, its value; U1 itself for the thrust); (NONE, 0) if none."""
    speed = _norm3(xm[S.VX], xm[S.VY], xm[S.VZ])
    if not speed <= speed_max:
        return codes[0], speed
    tilt = max(abs(xm[S.PHI]), abs(xm[S.THETA]))
    if not tilt <= tilt_max:
        return codes[1], tilt
    if not thrust <= thrust_max:
        return codes[2], xm[S.U1]
    rate = max(abs(xm[S.P]), max(abs(xm[S.Q]), abs(xm[S.R])))
    if not rate <= rate_max:
        return codes[3], rate
    return _R_NONE, 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _plausibility(xm, cfg) -> tuple:
    """The first plausibility limit the model view ``xm`` (14,) crosses: (reason, value)."""
    return _first_past(
        xm, xm[S.U1], cfg.max_speed_mps, cfg.max_tilt_rad, cfg.max_thrust_N,
        cfg.max_rate_radps, _PLAUSIBILITY_CODES,
    )  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def _diverged(xm, cfg) -> tuple:
    """The first divergence bound (``LoopConfig.diverge_*``, ``DIVERGENCE_FACTOR`` times a
    plausibility limit) the model view ``xm`` (14,) crosses, |U1| for the thrust: (reason,
    value); (NONE, 0)."""
    return _first_past(
        xm, abs(xm[S.U1]), cfg.diverge_speed_mps, cfg.diverge_tilt_rad, cfg.diverge_thrust_N,
        cfg.diverge_rate_radps, _DIVERGENCE_CODES,
    )  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def _finite_row(row) -> int:
    """The index of the first non-finite entry of a stored ``row``, -1 if none. ``rho`` and
    ``rho_est`` may be +inf (no obstacle, nothing seen): that is their value, not a fault."""
    for i in range(row.shape[0]):
        v = row[i]
        if not math.isfinite(v) and not ((i == G.COL_RHO or i == G.COL_RHO_EST) and v == np.inf):
            return i
    return -1


def _init_metrics(metrics: np.ndarray) -> None:
    metrics[:] = 0.0
    metrics[G.M_MIN_RHO] = np.inf
    metrics[G.M_COLLISION_T] = np.nan
    metrics[G.M_THRUST_MIN] = np.inf
    metrics[G.M_THRUST_MAX] = -np.inf
    metrics[G.M_MIN_ROTOR_F] = np.inf
    metrics[G.M_T_GOAL] = np.nan
    metrics[G.M_T_YAW] = np.nan


# ---------------------------------------------------------------------------------------------
# the driver


class RunEnd(NamedTuple):
    """How ``run_loop`` ended."""

    n_rows: int
    """Rows written."""
    status: int
    """``Status`` code."""
    t_end_s: float
    """Time of the last state (s)."""
    n_scans: int
    """Scans logged."""
    reason: int
    """``Reason`` code of the event that decided the status."""
    value: float
    """Its value (units of the reason)."""
    t_reason_s: float
    """When (s)."""
    stop: int
    """``Reason`` code of the event that stopped the run early (NONE: it ran to the end)."""
    stop_value: float
    """Its value (units of the reason)."""
    t_stop_s: float
    """When (s)."""


# the loop's state between chunks (``carry``): scalars, then the state x
C_K = 0  # the next step index
C_STATUS = 1
C_REASON = 2
C_VALUE = 3
C_T_REASON = 4
C_STOP = 5
C_STOP_VALUE = 6
C_T_STOP = 7
C_N_ROWS = 8
C_N_SCANS = 9
C_BEST = 10  # closest approach to the goal so far (m)
C_BEST_AT_WINDOW = 11  # ... at the last progress window
C_DONE = 12  # 1 once the run has ended
C_T = 13  # time of the last state (s)
C_X = 14  # the state follows


def new_carry(x0: np.ndarray, metrics: np.ndarray) -> np.ndarray:
    """The loop state of a run about to start from ``x0`` (14,; 18 with rotor states) (SI,
    ``model.state`` layout of its plant): step 0, nothing decided, no rows. Also resets the accumulators ``metrics``."""
    carry = np.zeros(C_X + x0.shape[0])
    carry[C_STATUS] = _COMPLETED
    carry[[C_VALUE, C_T_REASON, C_STOP_VALUE, C_T_STOP]] = np.nan
    carry[[C_BEST, C_BEST_AT_WINDOW]] = np.inf
    carry[C_X:] = x0
    _init_metrics(metrics)
    return carry


def end_of(carry: np.ndarray) -> RunEnd:
    """The ``RunEnd`` that ``carry`` holds (times in s)."""
    c = carry
    return RunEnd(
        n_rows=int(c[C_N_ROWS]),
        status=int(c[C_STATUS]),
        t_end_s=float(c[C_T]),
        n_scans=int(c[C_N_SCANS]),
        reason=int(c[C_REASON]),
        value=float(c[C_VALUE]),
        t_reason_s=float(c[C_T_REASON]),
        stop=int(c[C_STOP]),
        stop_value=float(c[C_STOP_VALUE]),
        t_stop_s=float(c[C_T_STOP]),
    )


def drive(spec, scr, out, rng, carry, k_stop) -> bool:
    """The loop of ``run_loop`` for the stages of ``spec`` (assembled once per combination of
    stage records; compiled as one function), on the loop state ``carry`` (C_X + 14,) (SI).
    Returns whether the run has ended."""
    return assemble_driver(stage_classes(spec))(spec, scr, out, rng, carry, k_stop)


@overload(drive)
def _drive_compiled(spec, scr, out, rng, carry, k_stop):  # type: ignore[no-untyped-def]
    return assemble_driver(stage_classes_of_type(spec))


@functools.cache
def assemble_driver(classes: tuple[type, ...]) -> Any:
    """The driver loop for one combination of stage records (``STAGE_FIELDS`` order)."""
    loop = assemble(classes)
    step, sample, rotor_forces = rk4(loop.derivative), loop.sample, loop.forces
    to_go = loop.to_go

    def run(spec, scr, out, rng, carry, k_stop):
        spec, scr, out = borrow_tree(spec), borrow_tree(scr), borrow_tree(out)
        c = borrowed_view(carry)
        if c[C_DONE] != 0.0:
            return True
        cfg, goal = spec.config, spec.goal
        rows, metrics = out.rows, out.metrics
        n = c.shape[0] - C_X
        x = borrowed_view(c[C_X:])
        # one buffer owns the integrator's memory, kept alive to the end; the loop works on
        # borrowed views of it
        buf = np.zeros(7 * n)
        xn = borrowed_view(buf[0:n])
        work = Rk4Work(
            borrowed_view(buf[n : 5 * n].reshape((4, n))),
            borrowed_view(buf[5 * n : 6 * n]),
            borrowed_view(buf[6 * n : 7 * n]),
        )
        system = ClosedLoop(spec, scr)
        rep, xm = scr.report, scr.xm
        dt = cfg.dt_s
        # the status and the event that decided it; the event that stopped the run, if any
        status, reason, value, t_reason = (
            int(c[C_STATUS]),
            int(c[C_REASON]),
            c[C_VALUE],
            c[C_T_REASON],
        )
        stop, stop_value, t_stop = int(c[C_STOP]), c[C_STOP_VALUE], c[C_T_STOP]
        n_rows, n_scans = int(c[C_N_ROWS]), int(c[C_N_SCANS])
        best, best_at_window = c[C_BEST], c[C_BEST_AT_WINDOW]
        k = int(c[C_K])
        t = c[C_T]
        done = False
        while k < k_stop:
            t = k * dt
            last = k == cfg.n_steps
            n_scans += sample(spec.sensor, k, x, spec, scr, out, rng)
            rep[R_FAIL_STATUS] = 0.0
            st_first, st_any = step(system, t, x, dt, work, xn)
            rho = rep[R_RHO]
            F1, F2, F3, F4 = rotor_forces(
                spec.allocation, rep[R_U1], rep[R_U2], rep[R_U3], rep[R_U4]
            )
            bad_column = -1
            if k % cfg.output_every == 0 and rows.shape[0] > 0:
                # a ring: a buffer shorter than the run keeps its latest rows (a batch keeps 2)
                row = rows[n_rows % rows.shape[0]]
                _log(row, t, xm, rep, F1, F2, F3, F4)
                bad_column = _finite_row(row)
                if bad_column < 0:
                    n_rows += 1
                    yaw_rate = abs(row[G.COL_STATE + S.R])
                    metrics[G.M_MAX_YAW_RATE] = max(metrics[G.M_MAX_YAW_RATE], yaw_rate)
            if st_first == FL_OK:
                f_min = min(min(F1, F2), min(F3, F4))
                excess = demand_excess(cfg, rep[R_D1], rep[R_D2], rep[R_D3], rep[R_D4])
                dist = _accumulate(
                    metrics, t, dt, x, xm, scr.outs, rho, f_min, excess, goal, cfg, last
                )
                # flags: the first of a collision and an implausible state decides the status
                if status == _COMPLETED:
                    if rho <= 0.0:
                        status, reason, value, t_reason = _COLLIDED, _R_COLLISION, rho, t
                    else:
                        code, val = _plausibility(xm, cfg)
                        if code != 0:
                            status, reason, value, t_reason = _IMPLAUSIBLE, code, val, t
                # stops
                code, val = _diverged(xm, cfg)
                if code != 0:
                    stop, stop_value, t_stop = code, val, t
                    if status in (_COMPLETED, _IMPLAUSIBLE):
                        status, reason, value, t_reason = _DIVERGED, stop, stop_value, t_stop
                    done = True
                    break
                if bad_column >= 0:
                    stop, stop_value, t_stop = _R_NOT_FINITE_OUTPUT, float(bad_column), t
                    if status in (_COMPLETED, _IMPLAUSIBLE):
                        status, reason, value, t_reason = _DIVERGED, stop, stop_value, t_stop
                    done = True
                    break
                # progress along the planner's way to the goal (the geodesic one, if any)
                left = to_go(spec.planner, x[0], x[1], x[2], dist)
                best = min(best, left)
                if cfg.progress_window_steps > 0 and k > 0 and k % cfg.progress_window_steps == 0:
                    if (
                        dist > cfg.trap_distance_m
                        and not best_at_window - best >= cfg.min_progress_m
                    ):
                        stop, stop_value, t_stop = _R_NO_PROGRESS, dist, t
                        if status == _COMPLETED:
                            status, reason, value, t_reason = _TRAPPED, stop, stop_value, t_stop
                        done = True
                        break
                    best_at_window = best
                if last and cfg.progress_window_steps > 0 and status == _COMPLETED:
                    speed = _norm3(xm[S.VX], xm[S.VY], xm[S.VZ])
                    if dist > cfg.goal_tolerance_m and speed < cfg.trapped_speed_mps:
                        status, reason, value, t_reason = _TRAPPED, _R_STOPPED_AWAY, dist, t
            if st_first != FL_OK or (st_any != FL_OK and not last):
                stop, stop_value, t_stop = int(rep[R_FAIL_STATUS]), rep[R_FAIL_VALUE], t
                if status == _COMPLETED:
                    status, reason, value, t_reason = _SINGULAR, stop, stop_value, t_stop
                done = True
                break
            if last:
                done = True
                break
            finite = True
            for i in range(n):
                if not math.isfinite(xn[i]):
                    finite = False
            far = _norm3(xn[0], xn[1], xn[2])
            if not finite or far > cfg.divergence_m:
                t = (k + 1) * dt
                stop = _R_NOT_FINITE if not finite else _R_TOO_FAR
                stop_value, t_stop = far, t
                if status in (_COMPLETED, _IMPLAUSIBLE):
                    status, reason, value, t_reason = _DIVERGED, stop, stop_value, t_stop
                done = True
                break
            metrics[G.M_PATH] += _norm3(xn[0] - x[0], xn[1] - x[1], xn[2] - x[2])
            for i in range(n):
                x[i] = xn[i]
            k += 1
            t = k * dt
        keep_alive_now(buf)
        c[C_K], c[C_STATUS], c[C_REASON], c[C_VALUE], c[C_T_REASON] = (
            k,
            status,
            reason,
            value,
            t_reason,
        )
        c[C_STOP], c[C_STOP_VALUE], c[C_T_STOP] = stop, stop_value, t_stop
        c[C_N_ROWS], c[C_N_SCANS], c[C_BEST], c[C_BEST_AT_WINDOW] = (
            n_rows,
            n_scans,
            best,
            best_at_window,
        )
        c[C_T] = t
        c[C_DONE] = 1.0 if done else 0.0
        return done

    return run


@njit(cache=True, error_model="numpy")
def run_loop(spec, scr, out, rng, carry, k_stop) -> bool:
    """Integrate the closed loop of ``spec`` (a ``RunSpec``) from the loop state ``carry``
    (C_X + 14,) (``new_carry``; times in s, the state in SI) up to step ``k_stop`` (exclusive; at most ``spec.config.n_steps``, the
    last) with the scratch ``scr``, the outputs ``out`` (``Outputs``) and the run's own
    random generator ``rng`` (the laser's noise; kept out of the records the loop passes at
    every stage). ``carry`` is updated in place, so a run goes on where a call left it (the
    loop runs in chunks that Python can interrupt). Returns whether the run has ended."""
    return drive(spec, scr, out, rng, carry, k_stop)
