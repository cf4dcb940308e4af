"""The eq. (4) model under feedback linearization against the ideal integrator chains.

With exact sensing and a drag-free model the linearization is exact, so the two plants must
fly the same outputs up to integration error (design §5); the chain plant's attitude, rates and
inputs come from differential flatness and must match the model's too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import quadfield
from quadfield.sim.signals import TRAJECTORY_COLUMNS

REPORT_SIMS = ["report-sim1", "report-sim2", "report-sim3"]


def _both(name: str, overrides: list[str] | None = None):
    scenario = quadfield.load_scenario(name, overrides or [])
    return quadfield.simulate(scenario, plant="model"), quadfield.simulate(scenario, plant="chain")


@pytest.fixture(scope="module", params=REPORT_SIMS)
def report_runs(request):
    return request.param, *_both(request.param)


def test_report_runs_complete(report_runs):
    name, model, chain = report_runs
    assert model.metrics["status"] == "completed", name
    assert chain.metrics["status"] == "completed", name
    duration = model.scenario.duration_s
    n_rows = round(duration / model.scenario.output_dt_s) + 1
    assert model.rows.shape == chain.rows.shape == (n_rows, len(TRAJECTORY_COLUMNS))
    np.testing.assert_allclose(model.t, np.arange(n_rows) * model.scenario.output_dt_s, atol=1e-9)


def test_model_and_chain_positions_agree(report_runs):
    name, model, chain = report_runs
    assert np.abs(model.position_m - chain.position_m).max() < 1e-6, name
    assert np.abs(model.psi - chain.psi).max() < 1e-6, name
    # the runs go somewhere: the agreement is not that of two vehicles at rest
    travelled = np.linalg.norm(model.position_m[-1] - model.position_m[0])
    assert travelled > 5.0


def test_every_stored_signal_agrees(report_runs):
    name, model, chain = report_runs
    for k, column in enumerate(TRAJECTORY_COLUMNS):
        a, b = model.rows[:, k], chain.rows[:, k]
        scale = max(1.0, float(np.abs(a).max()))
        assert np.abs(a - b).max() <= 1e-7 * scale, (name, column)


def test_model_and_chain_metrics_agree(report_runs):
    _, model, chain = report_runs
    for key in (
        "final_position_error_m",
        "min_clearance_m",
        "path_length_m",
        "max_speed_mps",
        "max_abs_roll_rad",
        "max_abs_pitch_rad",
        "thrust_min_N",
        "thrust_max_N",
    ):
        assert model.metrics[key] == pytest.approx(chain.metrics[key], rel=1e-6, abs=1e-9), key


def test_sim2_is_symmetric_in_x_and_y():
    """Sphere at (4, 4, 8), start (0, 0, 7), goal (7, 7, 7): the plane x = y is a mirror."""
    model, chain = _both("report-sim2")
    for run in (model, chain):
        assert np.abs(run.x - run.y).max() < 1e-9, run.plant
        assert np.abs(run.vx - run.vy).max() < 1e-9, run.plant
    # and the path does leave the straight line to go round the sphere: z is pushed down
    assert model.z.min() < 7.0 - 1e-2


@pytest.mark.parametrize(
    "overrides",
    [
        ["vehicle.rotor_speed_sum_rad_s=300.0"],
        [
            "vehicle.inertia_x_kg_m2=0.15",
            "vehicle.inertia_y_kg_m2=0.23",
            "vehicle.inertia_z_kg_m2=0.33",
            "vehicle.rotor_speed_sum_rad_s=-200.0",
            "vehicle.yaw_moment_coeff_m=0.02",
        ],
    ],
    ids=["gyroscopic", "asymmetric"],
)
def test_plants_agree_with_gyroscopic_and_asymmetric_vehicles(overrides):
    model, chain = _both("report-sim1", overrides)
    assert model.metrics["status"] == "completed"
    assert np.abs(model.position_m - chain.position_m).max() < 1e-6
    assert np.abs(model.psi - chain.psi).max() < 1e-6


@pytest.mark.parametrize(
    ("overrides", "threshold_m"),
    [
        (["vehicle.drag_x=0.5", "vehicle.drag_y=0.5", "vehicle.drag_z=0.5"], 0.1),
        (["vehicle.drag_p=0.5", "vehicle.drag_q=0.5", "vehicle.drag_r=0.5"], 1e-3),
    ],
    ids=["translational", "rotational"],
)
def test_drag_makes_the_plants_differ(overrides, threshold_m):
    """The FL ignores drag (as eq. 17 does): with drag the model no longer flies the chain."""
    model, chain = _both("report-sim1", overrides)
    assert model.metrics["status"] == "completed"
    assert np.abs(model.position_m - chain.position_m).max() > threshold_m
    # the chain plant has no drag at all: it is the same as the drag-free chain run
    clean = quadfield.simulate(quadfield.load_scenario("report-sim1"), plant="chain")
    np.testing.assert_array_equal(chain.position_m, clean.position_m)


def test_translational_drag_slows_the_model():
    drag = ["vehicle.drag_x=0.5", "vehicle.drag_y=0.5", "vehicle.drag_z=0.5"]
    model, chain = _both("report-sim1", [*drag, "duration_s=10"])
    # drag opposes the motion: the model has travelled less far along the path to the goal
    assert model.metrics["path_length_m"] < chain.metrics["path_length_m"]


@pytest.mark.parametrize("plant", ["model", "chain"])
@pytest.mark.parametrize("yaw", [-math.pi / 2, 2.5])
def test_hover_at_goal_stays_put(plant, yaw):
    overrides = [
        "obstacles=[]",
        "duration_s=20",
        "start.position_m=[7.0, 7.0, 7.0]",
        f"start.yaw_rad={yaw!r}",
        f"goal.yaw_rad={yaw!r}",
        "vehicle.rotor_speed_sum_rad_s=250.0",
    ]
    scenario = quadfield.load_scenario("report-sim1", overrides)
    run = quadfield.simulate(scenario, plant=plant)
    vp = quadfield.load_preset("report").params
    assert run.metrics["status"] == "completed"
    np.testing.assert_allclose(run.position_m, [[7.0, 7.0, 7.0]] * len(run.t), atol=1e-12)
    np.testing.assert_allclose(run.psi, yaw, atol=1e-12)
    for column in ("phi", "theta", "vx", "vy", "vz", "p", "q", "r", "eta", "U2", "U3", "U4"):
        np.testing.assert_allclose(run.signal(column), 0.0, atol=1e-12, err_msg=column)
    np.testing.assert_allclose(run.U1, vp.mass_kg * vp.gravity_m_per_s2, rtol=1e-14)
    np.testing.assert_allclose(
        [run.F1, run.F2, run.F3, run.F4], vp.mass_kg * vp.gravity_m_per_s2 / 4, rtol=1e-14
    )
    assert run.metrics["final_position_error_m"] < 1e-12
    assert run.metrics["time_to_goal_s"] == 0.0
    assert run.metrics["infeasible_fraction"] == 0.0


def test_hover_away_from_goal_does_not_stay_put():
    scenario = quadfield.load_scenario("report-sim1", ["obstacles=[]", "duration_s=5"])
    run = quadfield.simulate(scenario, plant="model")
    assert np.abs(run.position_m[-1] - run.position_m[0]).max() > 0.1
