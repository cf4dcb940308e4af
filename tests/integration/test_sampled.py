"""The sampled loop (control ticks with held inputs) against the continuous loop.

Derivation of the order: between ticks the sampled loop applies u(t_k) instead of u(t); with a
smooth closed loop u(t) - u(t_k) = O(T) at every instant and its mean over a period is
-u'(t_k) T / 2 + O(T^2), which does not cancel, so the state error over a fixed horizon is
O(T): first order. The plant's own RK4 steps (dt = 1 ms) add O(dt^4), far below. Halving T
must halve the largest position error: log2 of the ratio is 1 (0.9-1.1 asserted).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import quadfield
from quadfield.errors import InputError
from quadfield.sim.sampled import simulate_sampled

PERIODS_S = (0.02, 0.01, 0.005)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["report-sim1", "report-sim2", "report-sim3"])
def test_sampled_loop_converges_at_first_order(name):
    sc = quadfield.load_scenario(name, ["output_dt_s=0.02"])
    ref = quadfield.simulate(sc)
    errors = []
    for period in PERIODS_S:
        run = simulate_sampled(sc, period)
        assert run.metrics["status"] == ref.metrics["status"] == "completed"
        assert run.t.shape == ref.t.shape
        np.testing.assert_allclose(run.t, ref.t, rtol=0, atol=1e-9)
        errors.append(float(np.max(np.abs(run.position_m - ref.position_m))))
    orders = [math.log2(a / b) for a, b in itertools.pairwise(errors)]
    assert all(0.9 < p < 1.1 for p in orders), (errors, orders)


def test_first_tick_gives_the_continuous_loop_inputs():
    """At t = 0 both loops see the same state: the tick's inputs are the loop's, bit for bit."""
    sc = quadfield.load_scenario("report-sim1", ["duration_s=0.2", "output_dt_s=0.01"])
    ref = quadfield.simulate(sc)
    run = simulate_sampled(sc, 0.01)
    for name in ("U2", "U3", "U4", "rho", "F1", "F4"):
        assert run.signal(name)[0] == ref.signal(name)[0], name
    np.testing.assert_array_equal(run.rows[0, 1:15], ref.rows[0, 1:15])


def test_controller_state_advances_inside_the_tick():
    """U1 and eta are the controller's: after one tick U1 = U1 + T eta + T^2/2 U1~ exactly."""
    sc = quadfield.load_scenario("report-sim2", ["duration_s=0.04", "output_dt_s=0.02"])
    ref = quadfield.simulate(sc)
    run = simulate_sampled(sc, 0.02)
    T, ut1 = 0.02, ref.U1_ddot[0]
    assert run.U1[1] == pytest.approx(ref.U1[0] + T * ref.eta[0] + 0.5 * T * T * ut1, abs=1e-12)
    assert run.eta[1] == pytest.approx(ref.eta[0] + T * ut1, abs=1e-12)


@pytest.mark.parametrize("period", [0.0, -0.01, 0.0015, 0.03, math.nan])
def test_a_period_that_does_not_fit_the_steps_is_refused(period):
    sc = quadfield.load_scenario("report-sim1", ["duration_s=1"])
    with pytest.raises(InputError) as info:
        simulate_sampled(sc, period)
    assert info.value.key == "control_period_s"
    assert "whole multiple of dt_s" in info.value.problem


def test_the_sampled_loop_stops_on_a_singularity_with_its_guard():
    sc = quadfield.load_scenario("report-sim1", ["limits.min_thrust_N=7", "duration_s=1"])
    run = simulate_sampled(sc, 0.01)
    assert run.metrics["status"] == "singular"
    assert run.metrics["end_time_s"] == 0.0
    assert "thrust U1 = 6.278 N" in run.metrics["status_reason"]


def test_the_sampled_loop_scans_with_the_laser_like_the_continuous_one():
    """Scans at the ticks: the same scan times, the same first scan, the same status, and a
    path close to the continuous one. (No order is asserted here: the nearest return jumps from
    ray to ray, so the held percept is not a smooth function of the pose.)"""
    sets = ['sensing="laser"', "duration_s=20", "laser.noise_std_m=0.003", "laser.seed=5"]
    sc = quadfield.load_scenario("report-sim3", sets)
    ref = quadfield.simulate(sc)
    run = simulate_sampled(sc, 0.001)
    assert run.scans is not None and run.scans.t.shape == ref.scans.t.shape
    np.testing.assert_array_equal(run.scans.t, ref.scans.t)
    np.testing.assert_array_equal(run.scans.ranges[0], ref.scans.ranges[0])  # same first scan
    assert np.isfinite(run.scans.ranges).any()  # and it sees the cylinders
    assert run.metrics["status"] == ref.metrics["status"]
    assert 0 < np.max(np.abs(run.position_m - ref.position_m)) < 0.2
    with pytest.raises(InputError, match="scan period"):
        simulate_sampled(sc.with_overrides({"output_dt_s": 0.03, "duration_s": 19.98}), 0.003)
