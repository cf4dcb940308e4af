"""SPEC §8 metrics from the loop's accumulators and the stored rows."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quadfield.model.frames import wrap_angle
from quadfield.sim import signals as G
from quadfield.sim.loop import STATUS_COMPLETED, STATUS_NAMES, STATUS_TRAPPED

TRAPPED_SPEED_MPS = 1e-3
"""A run that ends slower than this (m/s), away from the goal, is trapped (a local minimum)."""


def _nan_to_none(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


def compute_metrics(
    acc: np.ndarray,
    rows: np.ndarray,
    status: int,
    t_end: float,
    goal: np.ndarray,
    tol_m: float,
    field: bool = True,
) -> dict[str, Any]:
    """The metrics dict: SPEC §8 names, then extras (``end_time_s``, ``collision_time_s``,
    ``jerk_rms_mps3``, ``max_abs_yaw_rate_radps``).

    ``acc`` the loop accumulators (``signals.M_*``), ``rows`` the stored rows, ``status`` the
    loop's code, ``t_end`` (s), ``goal`` (4,) [x, y, z (m), psi (rad)], ``tol_m`` goal tolerance
    (m). ``field``: potential-field guidance; only there can a run end ``trapped`` (stopped in
    a local minimum away from the goal). Final errors are always measured against ``goal``.
    """
    last = rows[-1]
    pos_err = float(np.linalg.norm(last[1:4] - goal[:3]))
    yaw_err = abs(wrap_angle(last[1 + 5] - goal[3]))
    speed_end = float(np.linalg.norm(last[1 + 6 : 1 + 9]))
    if field and status == STATUS_COMPLETED and pos_err > tol_m and speed_end < TRAPPED_SPEED_MPS:
        status = STATUS_TRAPPED
    steps = max(acc[G.M_STEPS], 1.0)
    duration = max(t_end, 1e-12)
    return {
        "final_position_error_m": pos_err,
        "final_yaw_error_rad": float(yaw_err),
        "time_to_goal_s": _nan_to_none(acc[G.M_T_GOAL]),
        "yaw_settle_time_s": _nan_to_none(acc[G.M_T_YAW]),
        "min_clearance_m": float(acc[G.M_MIN_RHO]),
        "collided": not math.isnan(acc[G.M_COLLISION_T]),
        "path_length_m": float(acc[G.M_PATH]),
        "max_speed_mps": float(acc[G.M_MAX_SPEED]),
        "max_abs_roll_rad": float(acc[G.M_MAX_ROLL]),
        "max_abs_pitch_rad": float(acc[G.M_MAX_PITCH]),
        "thrust_min_N": float(acc[G.M_THRUST_MIN]),
        "thrust_max_N": float(acc[G.M_THRUST_MAX]),
        "min_rotor_force_N": float(acc[G.M_MIN_ROTOR_F]),
        "infeasible_fraction": float(acc[G.M_INFEASIBLE_STEPS] / steps),
        "status": STATUS_NAMES[status],
        "end_time_s": float(t_end),
        "collision_time_s": _nan_to_none(acc[G.M_COLLISION_T]),
        "jerk_rms_mps3": math.sqrt(acc[G.M_JERK_SQ] / duration),
        "max_abs_yaw_rate_radps": float(np.max(np.abs(rows[:, 1 + 11]))),
    }
