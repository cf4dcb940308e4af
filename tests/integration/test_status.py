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
    """A tracked line out to 30 m with a divergence radius of 8 m (start and goal within it)."""
    res = run(
        [
            "start.position_m=[0, 0, 7]",
            "goal.position_m=[1, 0, 7]",
            'guidance="tracking"',
            'tracking.reference={type="line", start_m=[0, 0, 7], end_m=[30, 0, 7], duration_s=10}',
            "limits.divergence_m=8",
        ]
    )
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


# ---------------------------------------------------------------------------------------------
# statuses decided in the loop, on the worlds a new user meets


def world_run(generator, seed=0, **changes):
    from quadfield.scenario.loader import scenario_from_dict
    from quadfield.world import generators

    data = generators.world_to_scenario_dict(generators.generate(generator, seed), duration_s=60.0)
    data.update(changes)
    return quadfield.simulate(scenario_from_dict(data, generator))


@pytest.mark.slow
def test_a_collision_takes_priority_over_the_divergence_after_it():
    """A laser-fed forest run touches a tree at 16.3 s, then its state blows up: collided,
    and stopped_by says what stopped it."""
    res = world_run("poisson_forest", seed=3, sensing="laser")
    m = res.metrics
    assert m["status"] == "collided"
    assert m["collision_time_s"] == pytest.approx(16.313, abs=1e-3)
    assert "touched an obstacle" in m["status_reason"]
    # the state blows up: the run stops when the tilt is ten times past its limit, before
    # any number overflows, and every stored row is finite
    assert (
        m["stopped_by"] is not None
        and "tilt" in m["stopped_by"]
        and "divergence bound" in m["stopped_by"]
    )
    assert m["end_time_s"] > m["collision_time_s"]
    assert np.isfinite(np.delete(res.rows, [18, 24], axis=1)).all()
    # the first stored rho <= 0 is within an output step of the collision time
    first = res.t[np.argmax(res.rho <= 0)]
    assert first - 0.01 <= m["collision_time_s"] <= first


def test_the_concave_trap_is_trapped_not_completed():
    res = world_run("concave_trap")
    m = res.metrics
    assert m["status"] == "trapped"
    assert "no progress toward the goal" in m["status_reason"]
    assert m["final_position_error_m"] > 4.0
    window = res.scenario.limits.progress_window_s
    # stopped at a whole window, the distance to the goal no better than a window before
    assert m["end_time_s"] / window == pytest.approx(round(m["end_time_s"] / window))
    dist = np.linalg.norm(res.position_m - np.array(res.scenario.goal.position_m), axis=1)
    before = res.t <= m["end_time_s"] - window
    assert dist[before].min() - dist.min() < res.scenario.limits.min_progress_m


def test_the_progress_window_can_be_widened_or_switched_off():
    off = world_run("concave_trap", limits={"progress_window_s": 0.0})
    assert off.metrics["status"] == "completed"  # oscillating in front of the trap to the end
    assert off.metrics["end_time_s"] == 60.0


@pytest.mark.slow
def test_a_violent_forest_run_is_implausible_and_says_which_limit():
    res = world_run("poisson_forest", seed=3)
    m = res.metrics
    assert m["status"] == "implausible"
    assert "beyond limits.max_thrust_N" in m["status_reason"]
    # the reason's time is the first stored sample past the limit (to an output step)
    thrust_limit = res.scenario.limits.max_thrust_to_weight * 0.64 * 9.81
    first = res.t[np.argmax(thrust_limit < res.U1)]
    t_reason = float(m["status_reason"].rsplit("t = ", 1)[1].split()[0])
    assert first - 0.01 <= t_reason <= first + 1e-9
    # raising the limits lets it run on: the same path up to then
    loose = world_run(
        "poisson_forest",
        seed=3,
        limits={"max_thrust_to_weight": 1e6, "max_speed_mps": 1e6, "max_rate_radps": 1e6,
                "max_tilt_rad": 3.14159, "progress_window_s": 0.0},
    )  # fmt: skip
    assert loose.metrics["status"] != "implausible"
    n = min(len(res.t), len(loose.t))
    np.testing.assert_array_equal(res.rows[:n], loose.rows[:n])


@pytest.mark.parametrize("limit, value, text", [
    ("max_speed_mps", 0.5, "speed"),
    ("max_tilt_rad", 0.02, "tilt"),
    ("max_thrust_to_weight", 1.0001, "thrust"),
    ("max_rate_radps", 0.05, "body rate"),
])  # fmt: skip
def test_each_plausibility_limit_flags_the_run(limit, value, text):
    res = run([f"limits.{limit}={value}"])
    m = res.metrics
    assert m["status"] == "implausible"
    assert (
        m["status_reason"].startswith(text)
        and f"limits.{limit.replace('_to_weight', '_N')}" in m["status_reason"]
    )
    assert m["end_time_s"] == 60.0  # a flag: the run goes on
    assert m["stopped_by"] is None


@pytest.mark.parametrize(
    "name", ["report-sim1", "report-sim2", "report-sim3", "report-sim1-figures"]
)
@pytest.mark.parametrize("plant", ["model", "chain"])
def test_the_report_runs_complete(name, plant):
    m = run([], name=name, plant=plant).metrics
    assert m["status"] == "completed"
    assert m["status_reason"] is None and m["stopped_by"] is None


def test_the_figures_gain_set_on_sim3_is_flagged_implausible():
    """Sim 3 with the gain set of the report's plots flies past 900 m/s with thrusts above
    1 kN on a 0.64 kg vehicle: flagged at the first crossing, flown to the end."""
    m = run([], name="report-sim3-figures").metrics
    assert m["status"] == "implausible"
    assert m["end_time_s"] == 60.0
    assert m["max_speed_mps"] > 500


def test_singular_says_which_guard_with_its_value_and_time():
    res = run(["limits.min_cos=0.9999", "duration_s=10"])
    m = res.metrics
    assert m["status"] == "singular"
    reason = m["status_reason"]
    assert "limits.min_cos" in reason and "cos(" in reason
    t_reason = float(reason.rsplit("t = ", 1)[1].split()[0])
    assert t_reason == pytest.approx(m["end_time_s"])
    value = float(reason.split("= ", 1)[1].split()[0])
    assert abs(value) <= 0.9999
