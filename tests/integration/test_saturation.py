"""The controller's input limits (``[saturation]``, design §6): the thrust band with
anti-windup on eta, the torque bound, and the report's Gazebo built-ins that fly them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import quadfield
from quadfield.errors import InputError
from quadfield.model import state as S
from quadfield.sim import stages
from quadfield.sim.compile import compile_run
from quadfield.sim.sampled import simulate_sampled
from quadfield.sim.stages import InputSaturation, SaturatedFeedbackLinearization

LO, HI = 1.0, 20.0
CTRL = SaturatedFeedbackLinearization(None, 1e-3, 1e-3, LO, HI)
# a band that binds on Sim 1 with the authors' settings (hover m g = 6.2784 N), and a torque
# bound that binds on its turn
BINDING = [
    'sensing="exact"', "duration_s=20", "saturation.thrust_min_N=6.277",
    "saturation.thrust_max_N=6.33", "saturation.torque_max_N_m=0.02",
]  # fmt: skip


def _derivative(U1: float, eta: float, Ut1: float) -> tuple[float, float]:
    xs = np.zeros(S.N_EXTENDED)
    xs[S.U1], xs[S.ETA] = U1, eta
    out = np.full(S.N_EXTENDED, np.nan)
    stages._saturated_state_derivative.py_func(CTRL, xs, Ut1, out)
    return out[S.U1], out[S.ETA]


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0.0, 25.0), st.floats(-100.0, 100.0), st.floats(-1e3, 1e3),
)  # fmt: skip
@example(0.0, 2.2250738585072014e-308, -1.4982802730119636e-225)  # eta * U1~ underflows
def test_the_extension_is_eq15_inside_the_band_and_never_winds_out_at_a_bound(U1, eta, Ut1):
    dU1, deta = _derivative(U1, eta, Ut1)
    if LO < U1 < HI:  # inside: the dynamic extension of eq. (15) unchanged
        assert (dU1, deta) == (eta, Ut1)
        return
    outward = 1.0 if U1 >= HI else -1.0
    # U1 never moves further out, eta never grows further out (signs compared, not products:
    # products of tiny values underflow)
    assert dU1 * outward <= 0.0
    assert dU1 == (0.0 if np.sign(eta) == outward else eta)
    if np.sign(eta) != -outward and np.sign(Ut1) == outward:
        assert deta == 0.0
    else:
        assert deta == Ut1


@settings(max_examples=300, deadline=None)
@given(st.floats(0.0, 25.0), st.floats(-100.0, 100.0), st.floats(-1e3, 1e3))
def test_a_held_tick_keeps_u1_in_the_band_and_matches_the_exact_tick_inside(U1, eta, Ut1):
    T = 1e-3
    state = np.array([U1, eta])
    stages._saturated_advance.py_func(CTRL, state, T, Ut1)
    free = np.array([U1, eta])
    stages._fl_advance.py_func(None, free, T, Ut1)
    if LO < U1 < HI and LO <= free[0] <= HI:
        assert np.array_equal(state, free)
    elif LO <= U1 <= HI:
        assert LO <= state[0] <= HI
    outward = 1.0 if U1 >= HI else (-1.0 if U1 <= LO else 0.0)
    if outward and np.sign(eta) != -outward and np.sign(Ut1) == outward:
        assert state[1] == eta  # frozen: no windup while it pushes out


@settings(max_examples=200, deadline=None)
@given(*(st.floats(-1e7, 1e7) for _ in range(4)), st.floats(0.01, 100.0))
def test_the_allocation_clamps_thrust_and_every_torque(U1, U2, U3, U4, tau):
    arm, d = 0.165, 4.5e-7
    alloc = InputSaturation(LO, HI, tau / arm, tau / arm, tau / d)
    V1, V2, V3, V4 = stages._allocate_saturated.py_func(alloc, U1, U2, U3, U4)
    assert LO <= V1 <= HI and min(max(U1, LO), HI) == V1
    for torque, asked in ((arm * V2, arm * U2), (arm * V3, arm * U3), (d * V4, d * U4)):
        assert abs(torque) <= tau * (1 + 1e-12)
        if abs(asked) <= tau * (1 - 1e-12):
            assert torque == pytest.approx(asked, rel=1e-12)


def test_compile_builds_the_saturation_stages_from_the_scenario():
    spec = compile_run(quadfield.load_scenario("report-gazebo-sim1")).spec
    assert isinstance(spec.controller, SaturatedFeedbackLinearization)
    assert (spec.controller.thrust_min_N, spec.controller.thrust_max_N) == (1.0, 20.0)
    alloc = spec.allocation
    assert isinstance(alloc, InputSaturation)
    assert alloc.U2_max_N == pytest.approx(15.0 / 0.165) == alloc.U3_max_N
    assert alloc.U4_max_N == pytest.approx(15.0 / 4.5e-7)
    plain = compile_run(
        quadfield.load_scenario("report-gazebo-sim1", ["saturation.thrust_max_N=9"])
    )
    assert math.isinf(plain.spec.allocation.U4_max_N) is False
    free = quadfield.load_scenario("report-sim1")
    assert type(compile_run(free).spec.controller).__name__ == "FeedbackLinearization"


@pytest.fixture(scope="module")
def binding_runs():
    sc = quadfield.load_scenario("report-gazebo-sim1", BINDING)
    return sc, quadfield.simulate(sc, "model"), simulate_sampled(sc, sc.dt_s, "model")


def test_a_binding_band_holds_on_every_applied_input(binding_runs):
    sc, *runs = binding_runs
    vp = sc._vehicle
    for res in runs:
        applied = res.F1 + res.F2 + res.F3 + res.F4  # the forces of the applied inputs
        assert np.all(applied >= 6.277 - 1e-9) and np.all(applied <= 6.33 + 1e-9)
        for torque in (vp.arm_length_m * res.U2, vp.arm_length_m * res.U3):
            assert np.max(np.abs(torque)) <= 0.02 * (1 + 1e-12)
        # it binds: the band's edges and the torque bound are reached
        assert applied.max() == pytest.approx(6.33) and applied.min() == pytest.approx(6.277)
        assert np.max(np.abs(vp.arm_length_m * res.U2)) == pytest.approx(0.02)
        # the thrust state passes a bound by at most one step's eta dt
        over = np.maximum(res.U1 - 6.33, 6.277 - res.U1)
        assert np.all(over <= np.abs(res.eta).max() * sc.dt_s + 1e-12)
        assert res.metrics["collided"] is False


def test_eta_does_not_wind_up_while_the_thrust_sits_at_a_bound(binding_runs):
    _, res, _ = binding_runs
    at_top = (res.U1 >= 6.33) & (res.eta >= 0)
    pairs = at_top[:-1] & at_top[1:]
    assert pairs.sum() > 10  # the bound is held for a while
    assert np.all(np.diff(res.eta)[pairs] <= 1e-12)


def test_the_sampled_saturated_loop_follows_the_continuous_one(binding_runs):
    _, cont, samp = binding_runs
    gap = max(np.max(np.abs(getattr(cont, a) - getattr(samp, a))) for a in ("x", "y", "z"))
    assert gap < 5e-3  # the hold over one 1 ms tick (design §11.6)


@pytest.mark.parametrize(
    "sets, key, words",
    [
        (["saturation.thrust_max_N=6"], "saturation.thrust_max_N", "hover thrust"),
        (["saturation.thrust_min_N=7"], "saturation.thrust_min_N", "hover thrust"),
        (["rotor_limits.max_force_N=5"], "saturation", "rotor_limits"),
        (["saturation.torque_max_N_m=-1"], "saturation.torque_max_N_m", "greater than 0"),
        (["saturation.thrust_max_N=nan"], "saturation.thrust_max_N", ""),
    ],
)
def test_bad_limits_are_refused_naming_the_key(sets, key, words):
    with pytest.raises(InputError) as info:
        quadfield.load_scenario("report-gazebo-sim1", sets)
    assert info.value.key == key and words in info.value.problem


def test_the_chain_plant_refuses_limits():
    with pytest.raises(InputError) as info:
        compile_run(quadfield.load_scenario("report-gazebo-sim1"), "chain")
    assert info.value.key == "saturation"


def test_a_scenario_names_its_plant():
    sc = quadfield.load_scenario("report-gazebo-sim1", ["duration_s=0.5"])
    assert sc.plant == "mujoco" and quadfield.simulate(sc).plant == "mujoco"
    assert quadfield.simulate(sc, "model").plant == "model"
    assert quadfield.load_scenario("report-sim1").plant == "model"


@pytest.mark.slow
@pytest.mark.parametrize("sim", [1, 2, 3])
def test_the_gazebo_builtins_fly_clear_to_the_goal(sim):
    res = quadfield.simulate(quadfield.load_scenario(f"report-gazebo-sim{sim}"))
    m = res.metrics
    assert res.plant == "mujoco" and m["status"] == "completed", m.get("status_reason")
    assert m["min_clearance_m"] > 0.05 and not m["collided"]
    assert m["final_position_error_m"] < 0.25
    assert m["thrust_min_N"] >= 1.0 and m["thrust_max_N"] <= 20.0
