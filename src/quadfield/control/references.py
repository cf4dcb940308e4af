"""Reference trajectories for the outputs ``y = [x, y, z, ψ]`` with time derivatives 0..4.

The tracking law of eqs. (18)-(21) needs ``y_d`` and its derivatives up to the relative degree
(4 for position, 2 for yaw). Every reference is one record, :class:`Reference`, evaluated by one
kernel, :func:`evaluate_reference`, which fills ``out[i, k] = d^k y_i / dt^k`` at time t.

Two kinds share the record:

- ``REF_PIECEWISE_POLY``: polynomials of degree <= 9 in local time ``τ = t - breaks_s[k]`` on
  ``[breaks_s[k], breaks_s[k+1])``. Before the first break the first point is held, from the
  last break on the final point is held, both with zero derivatives.
- ``REF_CIRCLE``: ``p = c + R [cos(ωτ + φ0), sin(ωτ + φ0), 0]``, ``τ = t - t0``, constant yaw;
  before ``t0`` the τ = 0 point is held with zero derivatives.

Yaw is interpolated as the numbers given (no wrapping): pass the end yaw that turns the way
you want.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

REF_PIECEWISE_POLY = 0
"""``Reference.kind`` of a piecewise polynomial (hold, line, waypoints)."""
REF_CIRCLE = 1
"""``Reference.kind`` of a horizontal circle."""

N_OUTPUTS = 4
"""Outputs x, y, z (m) and ψ (rad)."""
N_DERIVATIVES = 5
"""Derivative orders 0..4 in every evaluation."""
N_COEFFS = 10
"""Polynomial coefficients per segment and output: degree <= 9."""

CX, CY, CZ, RADIUS_M, OMEGA_RAD_S, PHASE_RAD, YAW_RAD, T0_S = range(8)
"""Indices into ``Reference.circle``."""
N_CIRCLE = 8

# s(u) = 126u⁵ - 420u⁶ + 540u⁷ - 315u⁸ + 70u⁹: s(0)=0, s(1)=1, derivatives 1..4 zero at both ends.
SMOOTH_STEP_COEFFS = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0])


class Reference(NamedTuple):
    """A reference trajectory for ``y = [x, y, z, ψ]``; build one with :func:`hold`,
    :func:`line`, :func:`circle` or :func:`waypoints`.

    A simulation kernel takes the fields as separate arguments of :func:`evaluate_reference`.
    """

    kind: int
    """``REF_PIECEWISE_POLY`` (0) or ``REF_CIRCLE`` (1)."""
    breaks_s: np.ndarray
    """(n_seg+1,) s, strictly increasing segment break times (``[0.0]`` for a circle)."""
    coeffs: np.ndarray
    """(n_seg, 4, 10), coefficients in ``τ = t - breaks_s[k]``, ascending powers of τ (s);
    units m/s^p (rows x, y, z) and rad/s^p (row ψ). Shape (0, 4, 10) for a circle."""
    circle: np.ndarray
    """(8,) cx, cy, cz (m), radius_m, omega_rad_s, phase_rad, yaw_rad, t0_s; zeros when unused."""

    def evaluate(self, t: float) -> np.ndarray:
        """Value and derivatives at time ``t`` (s): (4, 5) with ``[i, k] = d^k y_i/dt^k``."""
        out = np.empty((N_OUTPUTS, N_DERIVATIVES))
        evaluate_reference(self.kind, self.breaks_s, self.coeffs, self.circle, float(t), out)
        return out


@njit(cache=True, error_model="numpy")
def _evaluate_polynomials(coeffs_seg: np.ndarray, tau: float, n_orders: int, out: np.ndarray):
    """``out[i, k] = d^k/dτ^k sum_p coeffs_seg[i, p] τ^p`` for k < n_orders; the rest zero.

    Shapes: coeffs_seg (4, n_coeffs), out (4, 5). Horner's rule on each derivative.
    """
    n_coeffs = coeffs_seg.shape[1]
    for i in range(N_OUTPUTS):
        for k in range(N_DERIVATIVES):
            acc = 0.0
            if k < n_orders:
                for p in range(n_coeffs - 1, k - 1, -1):
                    falling = 1.0  # p! / (p - k)!
                    for m in range(k):
                        falling *= p - m
                    acc = acc * tau + falling * coeffs_seg[i, p]
            out[i, k] = acc


@njit(cache=True, error_model="numpy")
def _evaluate_piecewise(breaks_s: np.ndarray, coeffs: np.ndarray, t: float, out: np.ndarray):
    """Piecewise polynomial, holding its end points outside ``[breaks_s[0], breaks_s[-1])``."""
    n_seg = coeffs.shape[0]
    if t < breaks_s[0]:
        _evaluate_polynomials(coeffs[0], 0.0, 1, out)
    elif t >= breaks_s[n_seg]:
        tau_end = breaks_s[n_seg] - breaks_s[n_seg - 1]
        _evaluate_polynomials(coeffs[n_seg - 1], tau_end, 1, out)
    else:
        seg = np.searchsorted(breaks_s, t, side="right") - 1
        _evaluate_polynomials(coeffs[seg], t - breaks_s[seg], N_DERIVATIVES, out)


@njit(cache=True, error_model="numpy")
def _evaluate_circle(circle: np.ndarray, t: float, out: np.ndarray):
    """Horizontal circle: d^k/dτ^k cos(θ) = ω^k cos(θ + kπ/2), likewise for sin."""
    out[:, :] = 0.0
    tau = t - circle[T0_S]
    moving = tau >= 0.0
    theta = circle[OMEGA_RAD_S] * tau + circle[PHASE_RAD] if moving else circle[PHASE_RAD]
    out[0, 0] = circle[CX] + circle[RADIUS_M] * np.cos(theta)
    out[1, 0] = circle[CY] + circle[RADIUS_M] * np.sin(theta)
    out[2, 0] = circle[CZ]
    out[3, 0] = circle[YAW_RAD]
    if moving:
        scale = circle[RADIUS_M]
        for k in range(1, N_DERIVATIVES):
            scale *= circle[OMEGA_RAD_S]
            out[0, k] = scale * np.cos(theta + 0.5 * np.pi * k)
            out[1, k] = scale * np.sin(theta + 0.5 * np.pi * k)


@njit(cache=True, error_model="numpy")
def evaluate_reference(
    kind: int,
    breaks_s: np.ndarray,
    coeffs: np.ndarray,
    circle: np.ndarray,
    t: float,
    out: np.ndarray,
) -> None:
    """Fill ``out`` (4, 5) with ``out[i, k] = d^k y_i/dt^k`` of the reference at time t (s).

    Rows x, y, z (m/s^k) and ψ (rad/s^k); columns derivative orders 0..4. Arguments are the
    fields of :class:`Reference` (see there for shapes). Defined for every finite t; a NaN
    t gives NaN everywhere.
    """
    if t != t:
        out[:, :] = np.nan
    elif kind == REF_CIRCLE:
        _evaluate_circle(circle, t, out)
    elif kind == REF_PIECEWISE_POLY:
        _evaluate_piecewise(breaks_s, coeffs, t, out)
    else:
        raise ValueError("evaluate_reference: unknown reference kind")


# ---------------------------------------------------------------- builders (plain Python)


def _finite_float(name: str, value: float) -> float:
    """``value`` as a finite float, else ValueError naming ``name``."""
    value_f = float(value)
    if not np.isfinite(value_f):
        raise ValueError(f"{name}: must be finite, got {value_f}")
    return value_f


def _positive_float(name: str, value: float) -> float:
    """``value`` as a finite float > 0, else ValueError naming ``name``."""
    value_f = _finite_float(name, value)
    if value_f <= 0.0:
        raise ValueError(f"{name}: must be > 0, got {value_f}")
    return value_f


def _finite_array(name: str, value: np.ndarray, shape: tuple[int | None, ...]) -> np.ndarray:
    """``value`` as a finite float64 array of ``shape`` (None: any length), else ValueError."""
    array = np.array(value, dtype=np.float64)
    wrong_length = any(n is not None and n != m for n, m in zip(shape, array.shape, strict=False))
    if array.ndim != len(shape) or wrong_length:
        expected = "(" + ", ".join("n" if n is None else str(n) for n in shape) + ")"
        raise ValueError(f"{name}: expected shape {expected}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: every entry must be finite, got {array}")
    return array


def _piecewise(breaks_s: np.ndarray, coeffs: np.ndarray) -> Reference:
    """A ``REF_PIECEWISE_POLY`` reference with contiguous float64 arrays."""
    return Reference(
        REF_PIECEWISE_POLY,
        np.ascontiguousarray(breaks_s, dtype=np.float64),
        np.ascontiguousarray(coeffs, dtype=np.float64),
        np.zeros(N_CIRCLE),
    )


def hold(position_m: np.ndarray, yaw_rad: float) -> Reference:
    """A constant point: position_m (3,) m, yaw_rad rad; every derivative zero at every t."""
    point = np.append(
        _finite_array("position_m", position_m, (3,)), _finite_float("yaw_rad", yaw_rad)
    )
    coeffs = np.zeros((1, N_OUTPUTS, N_COEFFS))
    coeffs[0, :, 0] = point
    return _piecewise(np.array([0.0, 1.0]), coeffs)


def line(
    start_m: np.ndarray,
    end_m: np.ndarray,
    *,
    start_yaw_rad: float = 0.0,
    end_yaw_rad: float | None = None,
    t_start_s: float = 0.0,
    duration_s: float,
) -> Reference:
    """Straight line from start_m (3,) m to end_m (3,) m, from t_start_s over duration_s (s).

    Timed by ``s(u) = 126u⁵ - 420u⁶ + 540u⁷ - 315u⁸ + 70u⁹``, ``u = τ / duration_s``, so velocity,
    acceleration, jerk and snap are zero at both ends. Yaw goes from start_yaw_rad to
    end_yaw_rad (rad; default: start_yaw_rad) with the same timing.
    """
    start = _finite_array("start_m", start_m, (3,))
    end = _finite_array("end_m", end_m, (3,))
    start_yaw = _finite_float("start_yaw_rad", start_yaw_rad)
    end_yaw = start_yaw if end_yaw_rad is None else _finite_float("end_yaw_rad", end_yaw_rad)
    t_start = _finite_float("t_start_s", t_start_s)
    duration = _positive_float("duration_s", duration_s)
    p0 = np.append(start, start_yaw)
    delta = np.append(end, end_yaw) - p0
    # y(τ) = p0 + Δ s(τ/T): the coefficient of τ^p is Δ a_p / T^p.
    scaled = SMOOTH_STEP_COEFFS / duration ** np.arange(N_COEFFS)
    coeffs = np.zeros((1, N_OUTPUTS, N_COEFFS))
    coeffs[0] = np.outer(delta, scaled)
    coeffs[0, :, 0] = p0
    return _piecewise(np.array([t_start, t_start + duration]), coeffs)


def circle(
    center_m: np.ndarray,
    radius_m: float,
    period_s: float,
    *,
    yaw_rad: float = 0.0,
    phase_rad: float = 0.0,
    t_start_s: float = 0.0,
) -> Reference:
    """Horizontal circle ``p = c + R [cos(ωτ + φ0), sin(ωτ + φ0), 0]``, ``ω = 2π/period_s``.

    center_m (3,) m; radius_m > 0 m; period_s > 0 s (counter-clockwise seen from +z);
    yaw_rad constant (rad); phase_rad φ0 (rad); ``τ = t - t_start_s``. Before t_start_s the
    τ = 0 point is held with zero derivatives (the velocity jumps to ωR at t_start_s).
    """
    center = _finite_array("center_m", center_m, (3,))
    params = np.zeros(N_CIRCLE)
    params[CX : CZ + 1] = center
    params[RADIUS_M] = _positive_float("radius_m", radius_m)
    params[OMEGA_RAD_S] = 2.0 * np.pi / _positive_float("period_s", period_s)
    params[PHASE_RAD] = _finite_float("phase_rad", phase_rad)
    params[YAW_RAD] = _finite_float("yaw_rad", yaw_rad)
    params[T0_S] = _finite_float("t_start_s", t_start_s)
    return Reference(REF_CIRCLE, np.zeros(1), np.zeros((0, N_OUTPUTS, N_COEFFS)), params)


def _hermite_unit_matrix() -> np.ndarray:
    """(10, 10): rows map ascending coefficients on u in [0, 1] to d^k/du^k at u=0 and u=1."""
    matrix = np.zeros((2 * N_DERIVATIVES, N_COEFFS))
    for k in range(N_DERIVATIVES):
        for p in range(k, N_COEFFS):
            falling = float(np.prod(np.arange(p - k + 1, p + 1)))  # p! / (p - k)!
            matrix[N_DERIVATIVES + k, p] = falling  # at u = 1
        matrix[k, k] = float(np.prod(np.arange(1, k + 1)))  # at u = 0: k!
    return matrix


def waypoints(points: np.ndarray, times_s: np.ndarray) -> Reference:
    """C⁴ piecewise degree-9 Hermite polynomial through waypoints at the given times.

    points (n, 4), rows [x, y, z, ψ] (m, m, m, rad), n >= 2; times_s (n,) s, strictly
    increasing. At each waypoint: the value; the velocity zero at the ends and
    ``(p_{k+1} - p_{k-1}) / (t_{k+1} - t_{k-1})`` in between; acceleration, jerk, snap zero.
    """
    points_f = _finite_array("points", points, (None, N_OUTPUTS))
    n = points_f.shape[0]
    if n < 2:
        raise ValueError(f"points: need at least 2 waypoints, got {n}")
    times = _finite_array("times_s", times_s, (n,))
    if not np.all(np.diff(times) > 0.0):
        raise ValueError(f"times_s: must be strictly increasing, got {times}")
    velocities = np.zeros_like(points_f)
    velocities[1:-1] = (points_f[2:] - points_f[:-2]) / (times[2:] - times[:-2])[:, None]
    unit_matrix = _hermite_unit_matrix()
    powers = np.arange(N_COEFFS)
    coeffs = np.zeros((n - 1, N_OUTPUTS, N_COEFFS))
    for k in range(n - 1):
        h = times[k + 1] - times[k]
        # Conditions on u = τ/h: d/du = h d/dτ; higher derivatives are zero.
        conditions = np.zeros((2 * N_DERIVATIVES, N_OUTPUTS))
        conditions[0] = points_f[k]
        conditions[1] = h * velocities[k]
        conditions[N_DERIVATIVES] = points_f[k + 1]
        conditions[N_DERIVATIVES + 1] = h * velocities[k + 1]
        unit_coeffs = np.linalg.solve(unit_matrix, conditions)  # (10, 4) on u
        coeffs[k] = (unit_coeffs / h ** powers[:, None]).T
    return _piecewise(times, coeffs)
