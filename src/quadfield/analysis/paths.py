"""Path geometry of a result and differences between results (numpy, after the run)."""

from __future__ import annotations

import math

import numpy as np

from quadfield.sim.result import Result
from quadfield.sim.signals import TRAJECTORY_COLUMNS


def acceleration(result: Result) -> np.ndarray:
    """(n, 3) acceleration in W (m/s^2) from attitude and thrust: ``R e3 U1/m - g e3``.

    Exact from the stored state (no differencing).
    """
    from quadfield.scenario.checks import vehicle_params

    vp = result.scenario._vehicle or vehicle_params(result.scenario)
    phi, theta, psi = result.phi, result.theta, result.psi
    cf, sf, ct, st, cp, sp = (
        np.cos(phi),
        np.sin(phi),
        np.cos(theta),
        np.sin(theta),
        np.cos(psi),
        np.sin(psi),
    )
    z_B = np.stack([cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf], axis=1)
    acc = z_B * (result.U1 / vp.mass_kg)[:, None]
    acc[:, 2] -= vp.gravity_m_per_s2
    return acc


def curvature(result: Result, min_speed_mps: float = 1e-3) -> np.ndarray:
    """(n,) path curvature ``|v x a| / |v|^3`` (1/m); NaN where the speed is below
    ``min_speed_mps`` (m/s) and the curvature is not defined."""
    v = np.stack([result.vx, result.vy, result.vz], axis=1)
    a = acceleration(result)
    speed = np.linalg.norm(v, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.linalg.norm(np.cross(v, a), axis=1) / speed**3
    kappa[speed < min_speed_mps] = np.nan
    return kappa


def sharpest_turn(result: Result, min_speed_mps: float = 0.05) -> dict[str, float]:
    """Where the path turns most sharply while moving faster than ``min_speed_mps`` (m/s):
    ``{"t_s", "x_m", "y_m", "z_m", "curvature_per_m"}``."""
    kappa = curvature(result, min_speed_mps)
    i = int(np.nanargmax(kappa))
    return {
        "t_s": float(result.t[i]),
        "x_m": float(result.x[i]),
        "y_m": float(result.y[i]),
        "z_m": float(result.z[i]),
        "curvature_per_m": float(kappa[i]),
    }


def deviation(a: Result, b: Result) -> dict[str, float]:
    """Largest absolute difference of every common signal of two runs on the same time grid,
    over the rows both have (signal name -> max |a - b| in its SI unit; equal values, +inf
    included, differ by 0; NaN when there is no common row); ``"position_m"`` is the largest
    distance (m)."""
    n = min(len(a.t), len(b.t))
    if n == 0:
        return {"position_m": math.nan, **dict.fromkeys(TRAJECTORY_COLUMNS[1:], math.nan)}
    with np.errstate(invalid="ignore"):
        gap = np.where(a.rows[:n] == b.rows[:n], 0.0, np.abs(a.rows[:n] - b.rows[:n]))
        distance = np.linalg.norm(a.position_m[:n] - b.position_m[:n], axis=1)
    out = {"position_m": float(np.max(distance))}
    for i, name in enumerate(TRAJECTORY_COLUMNS[1:], start=1):
        out[name] = float(np.max(gap[:, i]))
    return out


def value_at(result: Result, name: str, t_s: float) -> float:
    """Signal ``name`` linearly interpolated at time ``t_s`` (s)."""
    return float(np.interp(t_s, result.t, result.signal(name)))
