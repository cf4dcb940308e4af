"""Run metrics (design §8) from the loop's accumulators, its end and the stored rows."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quadfield.model import state as S
from quadfield.model.frames import wrap_angle
from quadfield.sim import signals as G
from quadfield.sim.status import Status, describe_reason

_POS = slice(G.COL_STATE + S.X, G.COL_STATE + S.Z + 1)
_VEL = slice(G.COL_STATE + S.VX, G.COL_STATE + S.VZ + 1)
_PSI = G.COL_STATE + S.PSI
_YAW_RATE = G.COL_STATE + S.R


def _nan_to_none(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def compute_metrics(
    acc: np.ndarray, rows: np.ndarray, end: Any, goal: Any, tol_m: float
) -> dict[str, Any]:
    """The metrics dict: the design §8 names, then extras (``end_time_s``,
    ``collision_time_s``, ``status_reason`` (what decided the status), ``stopped_by``
    (what stopped the run early), ``jerk_rms_mps3``, ``max_abs_yaw_rate_radps``).

    ``acc`` the loop accumulators (``signals.M_*``), ``rows`` the stored rows, ``end`` the
    loop's ``RunEnd``, ``goal`` the scenario's goal pose, ``tol_m`` goal tolerance (m).
    Missing values are None, everywhere: ``min_clearance_m`` without obstacles, the times
    never reached; the final errors and the yaw rate when no row was stored. Final errors are
    measured against the goal at the last stored row.
    """
    goal_p = np.asarray(goal.position_m, dtype=float)
    pos_err = yaw_err = max_yaw_rate = None  # no stored row: a run stopped at its start
    if rows.shape[0]:
        last = rows[-1]
        pos_err = float(np.linalg.norm(last[_POS] - goal_p))
        yaw_err = float(abs(wrap_angle(last[_PSI] - goal.yaw_rad)))
        # the largest |r| of every stored row: the loop's own (a batch passes its last row
        # alone) or the rows' (a sampled loop does not accumulate it)
        max_yaw_rate = max(float(acc[G.M_MAX_YAW_RATE]), float(np.max(np.abs(rows[:, _YAW_RATE]))))
    steps = max(acc[G.M_STEPS], 1.0)
    duration = max(end.t_end_s, 1e-12)
    return {
        "final_position_error_m": pos_err,
        "final_yaw_error_rad": yaw_err,
        "time_to_goal_s": _nan_to_none(acc[G.M_T_GOAL]),
        "yaw_settle_time_s": _nan_to_none(acc[G.M_T_YAW]),
        "min_clearance_m": _finite_or_none(acc[G.M_MIN_RHO]),
        "collided": not math.isnan(acc[G.M_COLLISION_T]),
        "path_length_m": float(acc[G.M_PATH]),
        "max_speed_mps": float(acc[G.M_MAX_SPEED]),
        "max_abs_roll_rad": float(acc[G.M_MAX_ROLL]),
        "max_abs_pitch_rad": float(acc[G.M_MAX_PITCH]),
        "thrust_min_N": float(acc[G.M_THRUST_MIN]),
        "thrust_max_N": float(acc[G.M_THRUST_MAX]),
        "min_rotor_force_N": float(acc[G.M_MIN_ROTOR_F]),
        "infeasible_fraction": float(acc[G.M_INFEASIBLE_STEPS] / steps),
        "saturated_fraction": float(acc[G.M_SATURATED_STEPS] / steps),
        "max_infeasible_demand_N": float(acc[G.M_MAX_EXCESS]),
        "status": Status(end.status).label,
        "end_time_s": float(end.t_end_s),
        "collision_time_s": _nan_to_none(acc[G.M_COLLISION_T]),
        "status_reason": describe_reason(end.reason, end.value, end.t_reason_s),
        "stopped_by": describe_reason(end.stop, end.stop_value, end.t_stop_s),
        "jerk_rms_mps3": math.sqrt(acc[G.M_JERK_SQ] / duration),
        "max_abs_yaw_rate_radps": max_yaw_rate,
    }
