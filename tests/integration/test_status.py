"""Run statuses (design §12) and early stops: every outcome is reported, nothing computed is lost."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import quadfield


def run(overrides, name="report-sim1", plant="model"):
    return quadfield.simulate(quadfield.load_scenario(name, overrides), plant)


def test_completed_run_reaches_end_time():
    res = run(["duration_s=5"])
    assert res.metrics["status"] == "completed"
    assert res.metrics["end_time_s"] == pytest.approx(5.0)
    assert res.t[-1] == pytest.approx(5.0)
    assert len(res.t) == 501


def test_singular_thrust_guard_stops_at_once_with_clear_status():
    # hover thrust is m g = 6.28 N; a guard above it makes the start singular (E4: U1 -> 0)
    res = run(["limits.min_thrust_N=7"])
    assert res.metrics["status"] == "singular"
    assert res.metrics["end_time_s"] == 0.0
    assert np.all(np.isfinite(res.rows))


def test_singular_attitude_guard_keeps_rows_up_to_the_stop():
    res = run(["limits.min_cos=0.99999"])
    m = res.metrics
    assert m["status"] == "singular"
    assert 0.0 < m["end_time_s"] < 1.0
    assert res.t[-1] <= m["end_time_s"] + 1e-12
    assert np.all(np.isfinite(res.rows)), "no NaN may leak out of a singular stop"
    # the stop happened because roll or pitch left the guard band: |cos| <= 0.99999
    last_tilt = max(abs(res.phi[-1]), abs(res.theta[-1]))
    assert np.cos(last_tilt) < 0.999995


def test_diverged_when_leaving_the_box():
    res = run(["limits.divergence_m=8"])
    assert res.metrics["status"] == "diverged"
    assert 0.0 < res.metrics["end_time_s"] < 60.0
    assert np.max(np.linalg.norm(res.position_m, axis=1)) <= 8.0


@pytest.mark.parametrize("plant", ["model", "chain"])
def test_collision_is_recorded_without_repulsion(plant):
    # with k_r = 0 the straight line to the goal crosses the inflated cylinder
    res = run(["gains.k_r=0"], plant=plant)
    m = res.metrics
    assert m["status"] == "collided" and m["collided"]
    assert m["min_clearance_m"] < 0
    # first contact: the first stored sample with rho <= 0 is within one output step of it
    first = res.t[np.argmax(res.rho <= 0)]
    assert first - 0.01 <= m["collision_time_s"] <= first
    assert np.all(np.isfinite(res.rows))


def test_goal_inside_the_c_obstacle_is_trapped():
    # the goal lies 1.3 m from the axis of a cylinder of radius 1 m inflated by r = 0.5 m:
    # attraction and repulsion balance before the goal (the "goal non-reachable" case)
    res = run(["goal.position_m=[3, 3.7, 7]", "duration_s=120"])
    m = res.metrics
    assert m["status"] == "trapped"
    assert m["final_position_error_m"] > 0.5
    assert m["min_clearance_m"] > 0


def test_no_obstacles_means_no_clearance():
    res = run(["obstacles=[]", "duration_s=2"])
    assert res.metrics["min_clearance_m"] is None  # one convention: missing is None
    assert json.loads(res.metrics_json())["min_clearance_m"] is None
    assert np.all(np.isinf(res.rho))


def test_kernels_run_without_the_jit():
    """NUMBA_DISABLE_JIT=1 runs the same code as plain Python and gives the same numbers."""
    code = (
        "import json, quadfield;"
        "r = quadfield.simulate(quadfield.load_scenario('report-sim1', ['duration_s=0.2']));"
        "print(json.dumps(r.rows[-1].tolist()))"
    )
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    plain = np.array(json.loads(out.stdout))
    compiled = run(["duration_s=0.2"]).rows[-1]
    np.testing.assert_allclose(plain, compiled, rtol=1e-12, atol=1e-12)
