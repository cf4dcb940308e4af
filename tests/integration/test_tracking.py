"""Tracking mode (report eqs. 18-21): the error dynamics have the poles the user chose.

With ``v_i = y_d^(r) + sum_j c_j e^(j)`` and ``e = y_d - y`` the error obeys
``e^(r) + c_{r-1} e^(r-1) + ... + c_0 e = 0``, whose solution from e(0) = e0, e^(k)(0) = 0 is
``sum_i a_i exp(lambda_i t)`` with ``sum_i a_i lambda_i^k = e0^(k)`` (a Vandermonde system).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import quadfield

START = np.array([0.0, 0.0, 7.0])


def sum_of_exponentials(poles: list[complex], initial, t: np.ndarray) -> np.ndarray:
    """Solution of the linear ODE with distinct characteristic roots ``poles`` from
    ``initial`` = [e, e', ..., e^(r-1)](0) (a scalar: e(0), zero derivatives)."""
    lam = np.asarray(poles, dtype=complex)
    vandermonde = np.vander(lam, len(lam), increasing=True).T  # [k, i] = lambda_i^k
    rhs = np.zeros(len(lam), dtype=complex)
    rhs[: np.size(initial)] = initial
    amplitudes = np.linalg.solve(vandermonde, rhs)
    return np.real(np.exp(np.outer(t, lam)) @ amplitudes)


def _pole_text(poles: list[complex]) -> str:
    items = [f"[{p.real}, {p.imag}]" if isinstance(p, complex) else f"{p}" for p in poles]
    return "[" + ", ".join(items) + "]"


def _hold_scenario(reference, yaw, poles_position, poles_yaw, extra=()):
    overrides = [
        "obstacles=[]",
        "guidance='tracking'",
        "duration_s=15",
        "dt_s=0.002",
        "tracking.reference.type='hold'",
        f"tracking.reference.position_m={list(reference)}",
        f"tracking.reference.yaw_rad={yaw}",
        f"tracking.poles_position={_pole_text(poles_position)}",
        f"tracking.poles_yaw={_pole_text(poles_yaw)}",
        f"goal.position_m={list(reference)}",
        f"goal.yaw_rad={yaw}",
        *extra,
    ]
    return quadfield.load_scenario("report-sim1", overrides)


POLE_SETS = {
    "real": ([-1.0, -1.5, -2.0, -2.5], [-2.0, -3.0]),
    "complex": (
        [complex(-1.0, 1.5), complex(-1.0, -1.5), -2.0, -3.0],
        [complex(-2.0, 1.0), complex(-2.0, -1.0)],
    ),
}


@pytest.mark.parametrize("plant", ["chain", "model"])
@pytest.mark.parametrize("poles", POLE_SETS.values(), ids=POLE_SETS.keys())
def test_hold_error_follows_the_designed_poles(plant, poles):
    poles_position, poles_yaw = poles
    reference, yaw = [2.0, -1.0, 8.0], 0.6
    scenario = _hold_scenario(reference, yaw, poles_position, poles_yaw)
    run = quadfield.simulate(scenario, plant=plant)
    assert run.metrics["status"] == "completed"
    t = run.t
    for axis in range(3):
        error = reference[axis] - run.position_m[:, axis]
        expected = sum_of_exponentials(poles_position, reference[axis] - START[axis], t)
        np.testing.assert_allclose(error, expected, rtol=0, atol=1e-9, err_msg=f"axis {axis}")
    yaw_error = yaw - run.psi
    np.testing.assert_allclose(yaw_error, sum_of_exponentials(poles_yaw, yaw, t), atol=1e-9)
    # the poles matter: a different (still stable) set would be far off
    other = sum_of_exponentials([-1.0, -1.2, -3.0, -4.0], reference[0] - START[0], t)
    assert np.abs((reference[0] - run.x) - other).max() > 1e-2


def test_sum_of_exponentials_solves_the_error_ode():
    poles = [-1.0, -1.5, -2.0, -2.5]
    c = np.poly(poles)[::-1][:-1]  # ascending c_0..c_3
    t = np.linspace(0.0, 5.0, 51)
    lam = np.asarray(poles, dtype=complex)
    amplitudes = np.linalg.solve(np.vander(lam, 4, increasing=True).T, [2.0, 0, 0, 0])
    derivs = [np.real(np.exp(np.outer(t, lam)) @ (amplitudes * lam**k)) for k in range(5)]
    assert np.abs(derivs[4] + sum(c[k] * derivs[k] for k in range(4))).max() < 1e-12
    np.testing.assert_allclose(sum_of_exponentials(poles, 2.0, t), derivs[0], atol=1e-14)
    np.testing.assert_allclose([d[0] for d in derivs[:4]], [2.0, 0, 0, 0], atol=1e-13)


CIRCLE_CENTER = np.array([1.0, -1.0, 7.5])
CIRCLE_RADIUS, CIRCLE_PERIOD, CIRCLE_PHASE, CIRCLE_YAW = 2.0, 10.0, 0.4, 0.3
DEFAULT_POSITION_POLES = [-1.0, -1.5, -2.0, -2.5]
DEFAULT_YAW_POLES = [-2.0, -3.0]


def _circle_scenario(duration: float = 30.0):
    overrides = [
        "obstacles=[]",
        "guidance='tracking'",
        f"duration_s={duration}",
        "tracking.reference.type='circle'",
        f"tracking.reference.center_m={CIRCLE_CENTER.tolist()}",
        f"tracking.reference.radius_m={CIRCLE_RADIUS}",
        f"tracking.reference.period_s={CIRCLE_PERIOD}",
        f"tracking.reference.yaw_rad={CIRCLE_YAW}",
        f"tracking.reference.phase_rad={CIRCLE_PHASE}",
        "goal.position_m=[0.0, 0.0, 7.0]",
    ]
    return quadfield.load_scenario("report-sim1", overrides)


def _circle_derivative(t: np.ndarray, k: int) -> np.ndarray:
    """d^k/dt^k of c + R [cos(w t + phi0), sin(w t + phi0), 0], shape (len(t), 3)."""
    w = 2 * math.pi / CIRCLE_PERIOD
    angle = w * t + CIRCLE_PHASE + k * math.pi / 2
    scale = CIRCLE_RADIUS * w**k
    z = CIRCLE_CENTER[2] * np.ones_like(t) if k == 0 else np.zeros_like(t)
    out = np.stack([scale * np.cos(angle), scale * np.sin(angle), z], axis=1)
    if k == 0:
        out[:, :2] += CIRCLE_CENTER[:2]
    return out


@pytest.mark.parametrize("plant", ["chain", "model"])
def test_circle_error_is_the_free_response_of_the_error_dynamics(plant):
    """The vehicle starts at rest off the circle; the reference moves from t = 0, so the error
    starts with the reference's derivatives and then obeys the homogeneous error ODE."""
    run = quadfield.simulate(_circle_scenario(), plant=plant)
    assert run.metrics["status"] == "completed"
    t = run.t
    zero = np.zeros(1)
    initial = np.stack([_circle_derivative(zero, k)[0] for k in range(4)], axis=1)  # (3, 4)
    initial[:, 0] -= START
    for axis in range(3):
        error = _circle_derivative(t, 0)[:, axis] - run.position_m[:, axis]
        expected = sum_of_exponentials(DEFAULT_POSITION_POLES, initial[axis], t)
        np.testing.assert_allclose(error, expected, rtol=0, atol=1e-10, err_msg=f"axis {axis}")
    yaw_expected = sum_of_exponentials(DEFAULT_YAW_POLES, CIRCLE_YAW, t)
    np.testing.assert_allclose(CIRCLE_YAW - run.psi, yaw_expected, atol=1e-9)


@pytest.mark.parametrize("plant", ["chain", "model"])
def test_circle_is_tracked(plant):
    run = quadfield.simulate(_circle_scenario(), plant=plant)
    error = np.linalg.norm(run.position_m - _circle_derivative(run.t, 0), axis=1)
    late = run.t >= 20.0
    assert error[0] > 1.0  # starts well off the circle
    assert error[late].max() < 1e-3
    assert np.abs(run.psi[late] - CIRCLE_YAW).max() < 1e-3
    # the vehicle really goes round: the speed approaches 2 pi R / T
    speed = np.hypot(run.vx, run.vy)
    np.testing.assert_allclose(speed[late], 2 * math.pi * CIRCLE_RADIUS / CIRCLE_PERIOD, rtol=1e-3)


@pytest.mark.parametrize("plant", ["chain", "model"])
def test_line_from_the_start_is_followed_without_error(plant):
    """A snap-smooth line starting where the vehicle hovers: zero initial error, so the error
    stays zero while position and yaw move (feedforward of snap and yaw acceleration)."""
    overrides = [
        "obstacles=[]",
        "guidance='tracking'",
        "duration_s=10",
        "tracking.reference.type='line'",
        "tracking.reference.start_m=[0.0, 0.0, 7.0]",
        "tracking.reference.end_m=[3.0, 2.0, 8.0]",
        "tracking.reference.start_yaw_rad=0.0",
        "tracking.reference.end_yaw_rad=1.2",
        "tracking.reference.t_start_s=1.0",
        "tracking.reference.duration_s=5.0",
        "goal.position_m=[3.0, 2.0, 8.0]",
        "goal.yaw_rad=1.2",
    ]
    run = quadfield.simulate(quadfield.load_scenario("report-sim1", overrides), plant=plant)
    assert run.metrics["status"] == "completed"
    # independent line: p0 + (p1 - p0) s(u), s the degree-9 smooth step
    u = np.clip((run.t - 1.0) / 5.0, 0.0, 1.0)
    s = 126 * u**5 - 420 * u**6 + 540 * u**7 - 315 * u**8 + 70 * u**9
    expected = np.array([0.0, 0.0, 7.0]) + np.outer(s, [3.0, 2.0, 1.0])
    np.testing.assert_allclose(run.position_m, expected, rtol=0, atol=1e-10)
    np.testing.assert_allclose(run.psi, 1.2 * s, rtol=0, atol=1e-10)
    assert run.metrics["final_position_error_m"] < 1e-10


@pytest.mark.parametrize(
    ("key", "poles"),
    [
        ("poles_position", "[1.0, -1.5, -2.0, -2.5]"),
        ("poles_position", "[0.0, -1.5, -2.0, -2.5]"),
        ("poles_position", "[[0.5, 1.0], [0.5, -1.0], -2.0, -2.5]"),
        ("poles_position", "[[-1.0, 1.0], -1.5, -2.0, -2.5]"),
        ("poles_yaw", "[-2.0, 3.0]"),
        ("poles_yaw", "[[0.0, 1.0], [0.0, -1.0]]"),
    ],
)
def test_non_hurwitz_poles_are_refused(key, poles):
    with pytest.raises(quadfield.InputError) as info:
        _hold_scenario(
            [1.0, 1.0, 7.0],
            0.0,
            [-1.0, -1.5, -2.0, -2.5],
            [-2.0, -3.0],
            [f"tracking.{key}={poles}"],
        )
    assert key in str(info.value)


def test_hurwitz_poles_are_accepted():
    scenario = _hold_scenario([1.0, 1.0, 7.0], 0.0, [-1.0, -1.5, -2.0, -2.5], [-2.0, -3.0])
    assert scenario.guidance == "tracking"
