"""Rotor algebra: eq. (2), its inverse (erratum E1) and the rotor speeds of eq. (1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadfield.model.allocation import forces_from_inputs, inputs_from_forces, rotor_speeds
from quadfield.vehicles import load_preset

B = load_preset("report").params.thrust_coeff_N_s2_per_rad2

force = st.floats(-1e3, 1e3, allow_nan=False)
positive_force = st.floats(0.01, 50.0, allow_nan=False)

# eq. (2) as a matrix: rows U1..U4, columns F1..F4
MIXER = np.array(
    [
        [1.0, 1.0, 1.0, 1.0],
        [-1.0, 0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0, 1.0],
        [-1.0, 1.0, -1.0, 1.0],
    ]
)


@settings(max_examples=300, deadline=None)
@given(force, force, force, force)
def test_inputs_from_forces_is_eq2(F1, F2, F3, F4):
    U = inputs_from_forces(F1, F2, F3, F4)
    assert U == (F1 + F2 + F3 + F4, F3 - F1, F4 - F2, F4 + F2 - F3 - F1)
    np.testing.assert_allclose(U, MIXER @ [F1, F2, F3, F4], rtol=1e-15, atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(force, force, force, force)
def test_forces_round_trip_through_inputs(F1, F2, F3, F4):
    back = forces_from_inputs(*inputs_from_forces(F1, F2, F3, F4))
    np.testing.assert_allclose(back, [F1, F2, F3, F4], rtol=0, atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(force, force, force, force)
def test_inputs_round_trip_through_forces(U1, U2, U3, U4):
    back = inputs_from_forces(*forces_from_inputs(U1, U2, U3, U4))
    np.testing.assert_allclose(back, [U1, U2, U3, U4], rtol=0, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(force, force, force, force)
def test_forces_from_inputs_is_the_matrix_inverse(U1, U2, U3, U4):
    expected = np.linalg.solve(MIXER, [U1, U2, U3, U4])
    np.testing.assert_allclose(forces_from_inputs(U1, U2, U3, U4), expected, atol=1e-10)


@settings(max_examples=200, deadline=None)
@given(positive_force, positive_force, positive_force, positive_force)
def test_printed_eq3_is_off_by_four_in_speed(F1, F2, F3, F4):
    """E1: the report prints Omega_i = 2 sqrt((U1 - 2 U2 - U4)/b) etc.; the inverse of eq. (2)
    with F_i = b Omega_i^2 is Omega_i = 1/2 sqrt(...). The printed speeds are 4x too large,
    i.e. they would produce 16x the rotor force."""
    U1, U2, U3, U4 = inputs_from_forces(F1, F2, F3, F4)
    radicands = [U1 - 2 * U2 - U4, U1 - 2 * U3 + U4, U1 + 2 * U2 - U4, U1 + 2 * U3 + U4]
    radicands = [max(r, 0.0) for r in radicands]  # clip rounding below zero
    printed = np.array([2.0 * math.sqrt(r / B) for r in radicands])
    true_speeds = np.sqrt(np.array([F1, F2, F3, F4]) / B)
    speeds = rotor_speeds(np.array(forces_from_inputs(U1, U2, U3, U4)), B)
    np.testing.assert_allclose(speeds, true_speeds, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(printed, 4.0 * true_speeds, rtol=1e-9, atol=1e-5)
    np.testing.assert_allclose(B * printed**2, 16.0 * np.array([F1, F2, F3, F4]), atol=1e-8)


def test_hover_split_is_even():
    weight = 0.64 * 9.81
    np.testing.assert_allclose(forces_from_inputs(weight, 0.0, 0.0, 0.0), [weight / 4] * 4)


@pytest.mark.parametrize(
    ("U", "expected"),
    [
        # pure roll input: rotor 3 up, rotor 1 down by U2/2
        ((4.0, 1.0, 0.0, 0.0), (0.5, 1.0, 1.5, 1.0)),
        # pure pitch input: rotor 4 up, rotor 2 down
        ((4.0, 0.0, 1.0, 0.0), (1.0, 0.5, 1.0, 1.5)),
        # pure yaw input: rotors 2, 4 up, rotors 1, 3 down by U4/4
        ((4.0, 0.0, 0.0, 2.0), (0.5, 1.5, 0.5, 1.5)),
    ],
)
def test_single_axis_inputs(U, expected):
    np.testing.assert_allclose(forces_from_inputs(*U), expected, rtol=1e-15)


def test_rotor_speeds_are_sqrt_of_force_over_b():
    forces = np.array([0.0, 1.0, 2.5, 1e-12])
    speeds = rotor_speeds(forces, B)
    np.testing.assert_allclose(speeds, np.sqrt(forces / B), rtol=1e-15)
    np.testing.assert_allclose(B * speeds**2, forces, rtol=1e-14)


def test_rotor_speeds_are_nan_for_negative_forces():
    forces = np.array([1.0, -1e-9, 0.0, -3.0])
    speeds = rotor_speeds(forces, B)
    assert np.isnan(speeds[1]) and np.isnan(speeds[3])
    assert speeds[0] == pytest.approx(math.sqrt(1.0 / B))
    assert speeds[2] == 0.0


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-10.0, 10.0, allow_nan=False), min_size=1, max_size=8))
def test_rotor_speeds_nan_exactly_where_infeasible(forces):
    speeds = rotor_speeds(np.array(forces), B)
    for f, w in zip(forces, speeds, strict=True):
        if f < 0:
            assert math.isnan(w)
        else:
            assert w >= 0.0 and B * w * w == pytest.approx(f, rel=1e-12, abs=1e-300)


def test_report_yaw_channel_asks_for_negative_forces():
    """E2 consequence: with d = 4.5e-7 a modest yaw acceleration needs |U4| ~ 1e5 N, which
    no rotor split with positive forces can give at hover thrust."""
    vp = load_preset("report").params
    r_dot = 0.1  # rad/s^2
    U4 = r_dot * vp.inertia_z_kg_m2 / vp.yaw_moment_coeff_m
    forces = np.array(forces_from_inputs(vp.mass_kg * vp.gravity_m_per_s2, 0.0, 0.0, U4))
    assert U4 > 1e4
    assert forces.min() < 0
    assert np.isnan(rotor_speeds(forces, vp.thrust_coeff_N_s2_per_rad2)).sum() == 2
