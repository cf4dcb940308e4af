"""The report's runs against two kinds of truth.

1. Golden values (``report_golden.json``, written by ``make_golden.py``): a fresh run must give
   the stored [x, y, z, psi] at 5, 10, 20, 40, 60 s and the main metrics. This catches any
   unintended change of the results.
2. Truth independent of this code: values read off the report's own figures (design §5.5), which
   the ``figures`` gain set must redraw (fig. 6 and fig. 11 of Sim 1); the closed-form yaw
   response; the symmetry x(t) = y(t) of Sim 2 and its path dipping under the sphere; Sim 1
   passing the cylinder.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

import quadfield

_spec = importlib.util.spec_from_file_location(
    "make_golden", Path(__file__).with_name("make_golden.py")
)
make_golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_golden)

GOLDEN = json.loads(make_golden.GOLDEN_PATH.read_text())

GOLDEN_TOL = 1e-6
"""Tolerance on golden values (m for positions and lengths, rad for psi, s for times). RK4 at
1 ms with a fixed step is deterministic: the same code gives the same bits on one machine, so
this only absorbs floating-point differences across machines, compilers and BLAS (fused
multiply-adds, libm); a real change of the dynamics, controller or field moves these values
by far more."""

FIGURE_TOL_M = 0.05
"""Reading tolerance of a position off the report's figures (m)."""
FIGURE_TOL_RAD = 0.03
"""Reading tolerance of a yaw angle off the report's figures (rad)."""


@pytest.fixture(scope="module")
def runs():
    return {
        name: quadfield.simulate(quadfield.load_scenario(name), GOLDEN["plant"])
        for name in GOLDEN["runs"]
    }


def test_golden_file_covers_the_report_runs():
    assert set(GOLDEN["runs"]) == {
        "report-sim1",
        "report-sim2",
        "report-sim3",
        "report-sim1-figures",
    }
    assert GOLDEN["plant"] == "model"
    assert GOLDEN["times_s"] == [5.0, 10.0, 20.0, 40.0, 60.0]
    assert GOLDEN["outputs"] == ["x", "y", "z", "psi"]
    for entry in GOLDEN["runs"].values():
        assert set(entry["outputs"]) == {"5", "10", "20", "40", "60"}
        assert set(entry["metrics"]) == set(make_golden.METRICS)


@pytest.mark.parametrize("name", sorted(GOLDEN["runs"]))
def test_outputs_match_golden(runs, name):
    fresh = make_golden.golden_entry(runs[name])["outputs"]
    for t, golden in GOLDEN["runs"][name]["outputs"].items():
        np.testing.assert_allclose(
            fresh[t], golden, rtol=0, atol=GOLDEN_TOL, err_msg=f"{name} at t = {t} s"
        )


@pytest.mark.parametrize("name", sorted(GOLDEN["runs"]))
def test_metrics_match_golden(runs, name):
    metrics = runs[name].metrics
    assert metrics["status"] == "completed"
    for key, golden in GOLDEN["runs"][name]["metrics"].items():
        if golden is None:
            assert metrics[key] is None, key
        else:
            assert metrics[key] == pytest.approx(golden, rel=0, abs=GOLDEN_TOL), key


def test_golden_comparison_can_fail(runs):
    """A run with slightly different gains is outside the golden tolerance."""
    other = quadfield.simulate(quadfield.load_scenario("report-sim1", ["gains.k_a=3.01"]), "model")
    fresh = make_golden.golden_entry(other)["outputs"]
    golden = GOLDEN["runs"]["report-sim1"]["outputs"]
    assert (
        max(abs(a - b) for t in golden for a, b in zip(fresh[t], golden[t], strict=True))
        > 100 * GOLDEN_TOL
    )


# --- independent truth: the report's figures (design §5.5) --------------------------------------


def at(result, name, t_s):
    return float(result.signal(name)[make_golden.output_row(result, t_s)])


def test_fig11_x_at_10s(runs):
    assert at(runs["report-sim1-figures"], "x", 10.0) == pytest.approx(5.45, abs=FIGURE_TOL_M)


@pytest.mark.parametrize(("t_s", "psi"), [(5.0, -0.72), (10.0, -1.12), (20.0, -1.45)])
def test_fig11_yaw(runs, t_s, psi):
    assert at(runs["report-sim1-figures"], "psi", t_s) == pytest.approx(psi, abs=FIGURE_TOL_RAD)


@pytest.mark.parametrize("name", sorted(GOLDEN["runs"]))
def test_yaw_is_the_closed_form_response(runs, name):
    """Repulsion acts on x, y, z only (eq. 31), so psi obeys psi'' = -k_psi psi' - k_y (psi -
    psi_goal) exactly under feedback linearization; from rest at psi = 0 with the two real roots
    l1, l2 of s^2 + k_psi s + k_y: psi = psi_g (1 - (l2 e^(l1 t) - l1 e^(l2 t)) / (l2 - l1))."""
    res = runs[name]
    gains, psi_goal = res.scenario.gains, res.scenario.goal.yaw_rad
    l1, l2 = np.roots([1.0, gains.k_psi, gains.k_y]).real
    exact = psi_goal * (1.0 - (l2 * np.exp(l1 * res.t) - l1 * np.exp(l2 * res.t)) / (l2 - l1))
    np.testing.assert_allclose(res.psi, exact, rtol=0, atol=1e-8)


def test_fig6_dip_near_x_4(runs):
    res = runs["report-sim1-figures"]
    band = (res.x > 3.5) & (res.x < 4.5)
    i = int(np.argmin(np.where(band, res.y, np.inf)))
    assert res.y[i] == pytest.approx(2.55, abs=FIGURE_TOL_M)
    # where a flat minimum sits along x is harder to read off a plot than its depth
    assert res.x[i] == pytest.approx(4.0, abs=0.15)
    assert 0 < i < len(res.y) - 1
    assert res.y[i] < res.y[i - 1] and res.y[i] <= res.y[i + 1]  # a true local minimum


def test_fig6_path_then_rises_through_4_7_3_5(runs):
    res = runs["report-sim1-figures"]
    assert np.all(np.diff(res.x) >= 0)  # x increases along the path, so y(x) is a function
    assert float(np.interp(4.7, res.x, res.y)) == pytest.approx(3.5, abs=FIGURE_TOL_M)


def test_fig6_sharp_turn_near_3_3(runs):
    """The path turns away from the cylinder near (3, 3): y(x) has a local maximum there."""
    res = runs["report-sim1-figures"]
    band = (res.x > 2.0) & (res.x < 4.0)
    i = int(np.argmax(np.where(band, res.y, -np.inf)))
    assert np.hypot(res.x[i] - 3.0, res.y[i] - 3.0) < 0.2


@pytest.mark.parametrize("name", ["report-sim2", "report-sim2-figures"])
def test_sim2_is_symmetric(name):
    """Start, goal and the sphere's centre lie on the plane x = y, so x(t) = y(t)."""
    res = quadfield.simulate(quadfield.load_scenario(name), "model")
    np.testing.assert_allclose(res.x, res.y, rtol=0, atol=1e-9)
    assert np.max(res.x) > 6.5  # and it flies, rather than trivially staying at 0


def test_sim2_dips_under_the_sphere(runs):
    """The sphere's centre (4, 4, 8) lies 1 m above the straight path at z = 7 m, so the
    repulsion pushes the path down: near the sphere's vertical axis it stays below 7 m."""
    res = runs["report-sim2"]
    near = np.hypot(res.x - 4.0, res.y - 4.0) < 0.5
    assert near.any()
    assert np.all(res.z[near] < 7.0)


@pytest.mark.parametrize("name", ["report-sim1", "report-sim1-figures"])
def test_sim1_passes_the_cylinder(runs, name):
    res = runs[name]
    assert res.metrics["collided"] is False
    assert res.metrics["min_clearance_m"] > 0
    distance = np.hypot(res.x - 3.0, res.y - 5.0) - 1.0 - res.scenario.navigation.radius_m
    assert np.min(distance) > 0
    assert np.min(distance) >= res.metrics["min_clearance_m"] - 1e-9
    assert np.hypot(res.x[-1] - 7.0, res.y[-1] - 7.0) < 0.2
