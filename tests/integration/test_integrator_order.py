"""Convergence order of the closed loop's fixed-step RK4 against an exact solution.

Without obstacles the potential-field law on the chain plant is linear and time-invariant:
per axis ``x'''' = -k_a (x - g) - k_vel x' - k_acc x'' - k_jerk x'''`` and
``psi'' = -k_y (psi - psi_g) - k_psi psi'`` (the wrapped yaw error stays small). Its exact
solution is the matrix exponential of the companion matrix, computed here by
eigen-decomposition. The model plant under exact feedback linearization has the same output
dynamics, so it must converge to the same solution at the same order.
"""

from __future__ import annotations

import numpy as np
import pytest

import quadfield

START = np.array([0.0, 0.0, 7.0])
GOAL = np.array([3.0, -2.0, 8.5])
GOAL_YAW = 0.5
# position poles -2, -5, -10, -20 and yaw poles -3, -15: a fastest pole of 20 rad/s keeps
# dt * 20 <= 0.2 at the largest step, and the errors well above rounding at the smallest
POSITION_GAINS = {"k_a": 2000.0, "k_vel": 1700.0, "k_acc": 420.0, "k_jerk": 37.0}
YAW_GAINS = {"k_y": 45.0, "k_psi": 18.0}
STEPS = [0.01, 0.005, 0.0025, 0.00125]


def companion(ascending: list[float]) -> np.ndarray:
    """Companion matrix of y^(n) = -sum_j c_j y^(j), state [y, y', ..., y^(n-1)]."""
    n = len(ascending)
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -np.asarray(ascending)
    return A


def exact_response(ascending: list[float], initial: np.ndarray, t: np.ndarray) -> np.ndarray:
    """y(t) of the linear ODE from ``initial`` = [y, y', ...](0): first row of exp(A t) x0."""
    A = companion(ascending)
    w, V = np.linalg.eig(A)
    coeffs = np.linalg.solve(V, initial.astype(complex))
    return np.real(np.exp(np.outer(t, w)) @ (V[0, :] * coeffs))


def test_exact_response_solves_the_ode():
    """The reference solution itself: check y'''' + c3 y''' + ... = 0 by differentiating."""
    c = [POSITION_GAINS[k] for k in ("k_a", "k_vel", "k_acc", "k_jerk")]
    A = companion(c)
    w, V = np.linalg.eig(A)
    x0 = np.array([1.0, 0.0, 0.0, 0.0])
    coeffs = np.linalg.solve(V, x0.astype(complex))
    t = np.linspace(0.0, 3.0, 31)
    derivs = [np.real(np.exp(np.outer(t, w)) @ (V[0, :] * coeffs * w**k)) for k in range(5)]
    residual = derivs[4] + sum(c[k] * derivs[k] for k in range(4))
    assert np.abs(residual).max() < 1e-9 * max(c)
    np.testing.assert_allclose([d[0] for d in derivs[:4]], x0, atol=1e-12)
    assert np.allclose(sorted(w.real), [-20.0, -10.0, -5.0, -2.0])
    assert np.allclose(exact_response(c, x0, t), derivs[0])


def _scenario(dt: float):
    gains = {**POSITION_GAINS, **YAW_GAINS}
    overrides = [
        "obstacles=[]",
        f"dt_s={dt}",
        "output_dt_s=0.01",
        "duration_s=10",
        f"goal.position_m={GOAL.tolist()}",
        f"goal.yaw_rad={GOAL_YAW}",
        *(f"gains.{k}={v}" for k, v in gains.items()),
    ]
    return quadfield.load_scenario("report-sim1", overrides)


def _errors(run) -> tuple[float, float]:
    c = [POSITION_GAINS[k] for k in ("k_a", "k_vel", "k_acc", "k_jerk")]
    t = run.t
    position_error = 0.0
    for axis in range(3):
        initial = np.array([START[axis] - GOAL[axis], 0.0, 0.0, 0.0])
        exact = GOAL[axis] + exact_response(c, initial, t)
        position_error = max(position_error, np.abs(run.position_m[:, axis] - exact).max())
    yaw_exact = GOAL_YAW + exact_response(
        [YAW_GAINS["k_y"], YAW_GAINS["k_psi"]], np.array([0.0 - GOAL_YAW, 0.0]), t
    )
    return position_error, float(np.abs(run.psi - yaw_exact).max())


@pytest.fixture(scope="module", params=["chain", "model"])
def errors(request) -> tuple[str, np.ndarray]:
    rows = []
    for dt in STEPS:
        run = quadfield.simulate(_scenario(dt), plant=request.param)
        assert run.metrics["status"] == "completed"
        assert len(run.t) == 1001 and run.t[-1] == pytest.approx(10.0)
        rows.append(_errors(run))
    return request.param, np.array(rows)


def test_errors_are_small_and_decrease(errors):
    plant, e = errors
    assert np.all(e[0] < 1e-3), plant
    assert np.all(np.diff(e, axis=0) < 0), plant
    # far above rounding at the smallest step, so the ratios measure truncation error
    assert np.all(e[-1] > 1e-12), plant


def test_observed_order_is_four(errors):
    plant, e = errors
    orders = np.log2(e[:-1] / e[1:])
    assert np.all(np.abs(orders - 4.0) < 0.3), (plant, orders)


def test_order_estimate_can_fail_for_a_wrong_reference():
    """A reference that differs from the true solution (here: slightly wrong gains) gives an
    error floor, not order 4: the check above depends on the exact solution being exact."""
    c = [POSITION_GAINS[k] for k in ("k_a", "k_vel", "k_acc", "k_jerk")]
    wrong = [c[0] * (1 + 1e-6), *c[1:]]
    floors = []
    for dt in STEPS[:3]:
        run = quadfield.simulate(_scenario(dt), plant="chain")
        initial = np.array([START[0] - GOAL[0], 0.0, 0.0, 0.0])
        exact = GOAL[0] + exact_response(wrong, initial, run.t)
        floors.append(np.abs(run.x - exact).max())
    orders = np.log2(np.array(floors[:-1]) / np.array(floors[1:]))
    assert np.all(orders < 3.0)
