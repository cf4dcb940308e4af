"""Differential flatness: the extended state is recovered from the outputs and derivatives.

A random extended model state is mapped to its flat outputs (position, velocity,
acceleration, jerk, psi, psi_dot) with the eq. (4) relations; ``extended_state_from_flat``
must give back the attitude, velocity, body rates, U1 and eta.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadfield.control.feedback_linearization import output_derivatives
from quadfield.model import state as S
from quadfield.model.flatness import extended_state_from_flat
from quadfield.vehicles import load_preset

REPORT = load_preset("report").params
VARIANTS = [REPORT, REPORT._replace(mass_kg=1.3, gravity_m_per_s2=9.78)]


def _elementary(phi: float, theta: float, psi: float) -> np.ndarray:
    c, s = math.cos, math.sin
    Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def flat_outputs(xs: np.ndarray, vp) -> tuple[np.ndarray, ...]:
    """Velocity, acceleration, jerk, psi, psi_dot from an extended state, by the model."""
    phi, theta, psi = xs[S.PHI], xs[S.THETA], xs[S.PSI]
    p, q, r, U1, eta = xs[S.P], xs[S.Q], xs[S.R], xs[S.U1], xs[S.ETA]
    R = _elementary(phi, theta, psi)
    m, g = vp.mass_kg, vp.gravity_m_per_s2
    acc = R[:, 2] * U1 / m - np.array([0.0, 0.0, g])
    # d/dt (R e3 U1) = R [w]x e3 U1 + R e3 eta = R [q U1, -p U1, eta]
    jerk = R @ np.array([q * U1, -p * U1, eta]) / m
    psi_dot = (math.sin(phi) * q + math.cos(phi) * r) / math.cos(theta)
    return xs[S.VX : S.VZ + 1].copy(), acc, jerk, psi, psi_dot


def _random_state(rng: np.random.Generator) -> np.ndarray:
    xs = np.empty(S.N_EXTENDED)
    xs[S.X : S.Z + 1] = rng.uniform(-10.0, 10.0, 3)
    xs[S.PHI] = rng.uniform(-1.0, 1.0)
    xs[S.THETA] = rng.uniform(-1.0, 1.0)
    xs[S.PSI] = rng.uniform(-math.pi, math.pi)
    xs[S.VX : S.VZ + 1] = rng.uniform(-3.0, 3.0, 3)
    xs[S.P : S.R + 1] = rng.uniform(-2.0, 2.0, 3)
    xs[S.U1] = rng.uniform(2.0, 20.0)
    xs[S.ETA] = rng.uniform(-5.0, 5.0)
    return xs


def _reconstruct(vel, acc, jerk, psi, psi_dot, vp) -> np.ndarray:
    out = np.full(S.N_EXTENDED, np.nan)
    extended_state_from_flat(vel, acc, jerk, psi, psi_dot, vp, out)
    return out


RECOVERED = slice(S.PHI, S.N_EXTENDED)


@pytest.mark.parametrize("seed", range(25))
def test_extended_state_is_recovered_from_flat_outputs(seed):
    rng = np.random.default_rng(seed)
    vp = VARIANTS[seed % len(VARIANTS)]
    xs = _random_state(rng)
    out = _reconstruct(*flat_outputs(xs, vp), vp)
    np.testing.assert_allclose(out[RECOVERED], xs[RECOVERED], rtol=1e-11, atol=1e-11)
    # positions are the caller's
    assert np.all(np.isnan(out[: S.Z + 1]))


@pytest.mark.parametrize("seed", range(10))
def test_round_trip_through_output_derivatives(seed):
    rng = np.random.default_rng(100 + seed)
    vp = VARIANTS[seed % len(VARIANTS)]
    xs = _random_state(rng)
    derivs = np.empty((4, 4))
    output_derivatives(xs, vp, derivs)
    out = _reconstruct(
        derivs[:3, 1].copy(),
        derivs[:3, 2].copy(),
        derivs[:3, 3].copy(),
        derivs[3, 0],
        derivs[3, 1],
        vp,
    )
    np.testing.assert_allclose(out[RECOVERED], xs[RECOVERED], rtol=1e-11, atol=1e-11)
    # and the reconstructed state has the same outputs
    again = np.empty((4, 4))
    out[: S.Z + 1] = xs[: S.Z + 1]
    output_derivatives(out, vp, again)
    np.testing.assert_allclose(again, derivs, rtol=1e-12, atol=1e-12)


def test_hover_flat_outputs_give_level_attitude_and_weight_thrust():
    vp = REPORT
    zero = np.zeros(3)
    out = _reconstruct(zero, zero, zero, 0.7, 0.0, vp)
    np.testing.assert_allclose(out[[S.PHI, S.THETA]], 0.0, atol=1e-15)
    assert out[S.PSI] == 0.7
    assert out[S.U1] == pytest.approx(vp.mass_kg * vp.gravity_m_per_s2, rel=1e-15)
    np.testing.assert_allclose(out[S.VX :], [0, 0, 0, 0, 0, 0, out[S.U1], 0], atol=1e-15)


tilt = st.floats(-1.4, 1.4, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    tilt,
    tilt,
    st.floats(-math.pi, math.pi, allow_nan=False),
    st.tuples(*[st.floats(-3.0, 3.0, allow_nan=False)] * 3),
    st.floats(0.5, 30.0, allow_nan=False),
    st.floats(-10.0, 10.0, allow_nan=False),
)
def test_recovery_property(phi, theta, psi, rates, U1, eta):
    vp = REPORT
    xs = np.zeros(S.N_EXTENDED)
    xs[S.PHI], xs[S.THETA], xs[S.PSI] = phi, theta, psi
    xs[S.P : S.R + 1] = rates
    xs[S.U1], xs[S.ETA] = U1, eta
    out = _reconstruct(*flat_outputs(xs, vp), vp)
    # near |phi| or |theta| = 1.4 the inversion loses about 1/cos of the digits
    tol = 1e-12 / (math.cos(phi) * math.cos(theta)) ** 2
    np.testing.assert_allclose(out[RECOVERED], xs[RECOVERED], rtol=tol, atol=tol * (1 + abs(eta)))
