"""The sampled controller's settings (``[controller]``, design §11.6): its rate, the
finite-difference derivatives of the report authors' Gazebo controller, velocity noise, and the
yaw-rate band they make (the report's fig. 5)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadfield
from quadfield.analysis import band, yaw_rate
from quadfield.errors import InputError
from quadfield.sim.sampled import simulate_sampled
from quadfield.sim.stages import difference_outputs

FD = 'controller.derivatives="finite_difference"'
NOISE = "controller.velocity_noise_mps=2e-4"


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-10, 10), min_size=9, max_size=9),
    st.floats(1e-4, 0.05),
    st.integers(2, 30),
)
def test_backward_differences_are_exact_on_a_quadratic_velocity(c, T, n):
    """v(t) = c0 + c1 t + c2 t^2 per axis: the difference of v over T is v'(t - T/2) exactly,
    the difference of that is 2 c2 exactly (up to rounding)."""
    c = np.array(c).reshape(3, 3)
    memory = np.zeros((3, 3))
    outs = np.zeros((4, 4))
    for k in range(n):
        t = k * T
        outs[:3, 1] = c[:, 0] + c[:, 1] * t + c[:, 2] * t * t
        outs[:3, 2], outs[:3, 3] = 7.0, 9.0  # the state's values: kept at the first tick only
        difference_outputs.py_func(memory, T, outs)
    tm = (n - 1) * T - T / 2
    scale = 1.0 + np.abs(c).sum() * (1 + n * T) ** 2
    assert np.allclose(outs[:3, 2], c[:, 1] + 2 * c[:, 2] * tm, atol=1e-9 * scale / T)
    if n >= 3:
        assert np.allclose(outs[:3, 3], 2 * c[:, 2], atol=1e-9 * scale / T**2)
    assert memory[2, 0] == n


def test_a_controller_rate_flies_the_sampled_loop_on_the_model_plant():
    sc = quadfield.load_scenario("report-sim1", ["duration_s=5", "controller.rate_hz=100"])
    res = quadfield.simulate(sc, "model")
    ref = simulate_sampled(sc, 0.01, "model")
    assert np.array_equal(res.rows, ref.rows)
    cont = quadfield.simulate(quadfield.load_scenario("report-sim1", ["duration_s=5"]))
    assert not np.array_equal(res.rows, cont.rows)


def test_finite_differences_of_exact_states_follow_the_state_derivatives():
    """At 1 kHz the differences lag by half a tick and one tick: the flights agree to O(T)."""
    base = ["duration_s=20", 'sensing="exact"']
    ref = quadfield.simulate(quadfield.load_scenario("report-gazebo-sim1", base))
    fd = quadfield.simulate(quadfield.load_scenario("report-gazebo-sim1", [*base, FD]))
    gap = np.max(np.linalg.norm(ref.position_m - fd.position_m, axis=1))
    assert 0 < gap < 1e-2


def test_velocity_noise_reaches_the_controller_but_not_the_rows():
    sc = quadfield.load_scenario(
        "report-sim1", ["duration_s=10", "controller.velocity_noise_mps=0.01"]
    )
    res = quadfield.simulate(sc, "model")
    clean = quadfield.simulate(sc.with_overrides({"controller.velocity_noise_mps": 0.0}), "model")
    assert not np.array_equal(res.rows, clean.rows)  # the controller saw the noise
    dt = res.t[1] - res.t[0]
    central = (res.x[2:] - res.x[:-2]) / (2 * dt)  # the rows' velocity is the vehicle's own
    assert np.max(np.abs(central - res.vx[1:-1])) < 1e-3 < 0.01
    again = quadfield.simulate(sc, "model")
    assert np.array_equal(res.rows, again.rows)  # reproducible from laser.seed


@pytest.mark.parametrize(
    "sets, key, plant",
    [
        (["controller.rate_hz=300"], "controller.rate_hz", None),
        (['sensing="laser"', "controller.rate_hz=40"], "controller.rate_hz", None),
        (["controller.velocity_noise_mps=-1"], "controller.velocity_noise_mps", None),
        (['controller.derivatives="spline"'], "controller.derivatives", None),
        ([FD], "controller", "chain"),
    ],
)
def test_bad_controller_settings_are_refused_naming_the_key(sets, key, plant):
    with pytest.raises(InputError) as info:
        quadfield.simulate(quadfield.load_scenario("report-sim1", sets), plant)
    assert info.value.key == key


@pytest.fixture(scope="module")
def bands():
    """The yaw-rate band of the Gazebo Sim 1 (80 s on MuJoCo, the authors' laser) for each
    combination of derivatives and velocity noise (rad/s)."""
    out = {}
    for label, sets in {
        "state": [],
        "state+noise": [NOISE],
        "fd": [FD],
        "fd+noise": [FD, NOISE],
    }.items():
        res = quadfield.simulate(quadfield.load_scenario("report-gazebo-sim1", sets))
        out[label] = band(res.t, yaw_rate(res))
    return out


@pytest.mark.slow
def test_finite_differences_amplify_noise_into_the_reports_yaw_rate_band(bands):
    """Fig. 5: about +-0.05-0.1 rad/s with finite differences and 0.2 mm/s of velocity noise;
    the default derivatives, under the same noise, stay at the noiseless band."""
    assert 0.05 <= bands["fd+noise"] <= 0.2
    assert bands["fd+noise"] > 100 * bands["state+noise"]
    assert bands["state+noise"] == pytest.approx(bands["state"], rel=0.1)
    assert bands["fd"] == pytest.approx(bands["state"], rel=0.1)  # no noise, nothing to amplify
