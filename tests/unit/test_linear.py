"""Hurwitz gains from poles (report eqs. 18-21) against hand expansions and the error ODE."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadfield.control.linear import (
    check_hurwitz,
    coefficients_from_poles,
    is_hurwitz,
    poles_from_coefficients,
)


@pytest.mark.parametrize(
    ("poles", "expected"),
    [
        ([-1.0, -2.0, -3.0, -4.0], [24.0, 50.0, 35.0, 10.0]),
        ([-3.0], [3.0]),
        ([-1.0, -1.0], [1.0, 2.0]),  # (s + 1)²
        ([-1 + 2j, -1 - 2j], [5.0, 2.0]),  # s² + 2s + 5
        ([-1 + 1j, -2.0, -1 - 1j], [4.0, 6.0, 4.0]),  # (s² + 2s + 2)(s + 2)
        ([-2.0, -2.0, -2.0, -2.0], [16.0, 32.0, 24.0, 8.0]),  # (s + 2)⁴
    ],
)
def test_known_expansions(poles, expected):
    c = coefficients_from_poles(poles)
    assert c.dtype == np.float64
    assert c.shape == (len(poles),)
    np.testing.assert_allclose(c, expected, rtol=1e-14)


def test_conjugate_pairs_in_any_order_and_within_tolerance():
    a = coefficients_from_poles([-1 - 3j, -0.5, -2 + 1j, -1 + 3j, -2 - 1j])
    b = coefficients_from_poles([-0.5, -1 + 3j, -1 - 3j, -2 - 1j, -2 + 1j])
    np.testing.assert_allclose(a, b, rtol=1e-14)
    nearly = coefficients_from_poles([-1 + 2j, -1 - (2 + 1e-12) * 1j])
    np.testing.assert_allclose(nearly, [5.0, 2.0], rtol=1e-11)


@pytest.mark.parametrize(
    ("poles", "message"),
    [
        ([-1.0, 0.5], "not in the open left half-plane"),
        ([-1.0, 0.0], "not in the open left half-plane"),
        ([1j, -1j], "not in the open left half-plane"),
        ([0.1 + 1j, 0.1 - 1j], "not in the open left half-plane"),
        ([-1 + 1j, -2.0], "no conjugate partner"),
        ([-1 + 1j, -1 - 1.001j], "no conjugate partner"),
        ([-1 + 1j, -1 + 1j], "no conjugate partner"),
        ([], "non-empty"),
        ([-1.0, np.nan], "finite"),
    ],
)
def test_refuses_bad_poles(poles, message):
    with pytest.raises(ValueError, match=message):
        coefficients_from_poles(poles)


def test_is_hurwitz_known_cases():
    assert is_hurwitz([24.0, 50.0, 35.0, 10.0])
    assert is_hurwitz([5.0, 2.0])
    assert not is_hurwitz([1.0, -1.0])  # s² - s + 1: RHP pair
    assert not is_hurwitz([0.0, 1.0])  # root at 0
    assert not is_hurwitz([1.0, 0.0])  # s² + 1: on the axis
    assert not is_hurwitz([-2.0, 1.0])  # s² + s - 2: root at +1
    assert not is_hurwitz([1.0, 1.0, 1.0])  # (s + 1)(s² + 1): positive but marginal
    assert not is_hurwitz([1.0, 1.0, 2.0, 2.0, 1.0])  # (s + 1)(s² + 1)²: repeated on the axis
    assert not is_hurwitz([1.0, 1.0, 1.0, 1.0, 1.0])  # all positive, RHP pair
    assert not is_hurwitz([np.nan, 1.0])


def test_check_hurwitz_names_gains_and_roots():
    check_hurwitz([24.0, 50.0, 35.0, 10.0], "gains.x")
    with pytest.raises(ValueError, match=r"gains\.z.*not Hurwitz.*Re >= 0"):
        check_hurwitz([1.0, 1.0, 1.0, 1.0, 1.0], "gains.z")
    with pytest.raises(ValueError, match=r"gains\.psi.*not all finite"):
        check_hurwitz([np.inf, 1.0], "gains.psi")
    with pytest.raises(ValueError, match="non-empty"):
        check_hurwitz([], "gains.x")


def test_round_trip_poles_coefficients_poles():
    poles = np.array([-0.5, -1 + 2j, -1 - 2j, -3.0, -4 + 0.5j, -4 - 0.5j])
    back = poles_from_coefficients(coefficients_from_poles(poles))
    assert back.dtype == np.complex128
    np.testing.assert_allclose(np.sort_complex(back), np.sort_complex(poles), rtol=1e-10)


real_pole = st.floats(-10.0, -0.1)
complex_pair = st.tuples(st.floats(-10.0, -0.1), st.floats(0.1, 10.0))


@settings(max_examples=200, deadline=None)
@given(reals=st.lists(real_pole, max_size=4), pairs=st.lists(complex_pair, max_size=3))
def test_random_lhp_poles_give_hurwitz_gains(reals, pairs):
    poles = np.array(
        reals + [complex(re, im) for re, im in pairs] + [complex(re, -im) for re, im in pairs]
    )
    if poles.size == 0:
        return
    c = coefficients_from_poles(poles)
    assert np.all(c > 0.0)
    assert is_hurwitz(c)
    check_hurwitz(c, "random")
    # Each pole is a root of s^r + c_{r-1}s^(r-1) + ... + c_0 (residual relative to term sizes).
    for pole in poles:
        terms = np.append(c, 1.0) * pole ** np.arange(c.size + 1)
        assert abs(terms.sum()) <= 1e-12 * np.abs(terms).sum()


def _rk4_error_trajectory(c, e0, dt, n_steps):
    """Integrate e^(r) = -sum c_j e^(j) in companion form; returns e(t_k), shape (n_steps+1,)."""
    r = c.size
    A = np.zeros((r, r))
    A[:-1, 1:] = np.eye(r - 1)
    A[-1, :] = -c
    x = np.array(e0, dtype=float)
    e = [x[0]]
    for _ in range(n_steps):
        k1 = A @ x
        k2 = A @ (x + 0.5 * dt * k1)
        k3 = A @ (x + 0.5 * dt * k2)
        k4 = A @ (x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        e.append(x[0])
    return np.array(e)


def test_tracking_error_decays_at_the_slowest_pole_rate():
    # Distinct real poles: e(t) = Σ a_i exp(λ_i t), dominated by exp(-0.5 t) for large t.
    c = coefficients_from_poles([-0.5, -2.0, -3.0, -5.0])
    dt = 1e-3
    e = np.abs(_rk4_error_trajectory(c, [1.0, 0.0, 0.0, 0.0], dt, 30_000))
    t1, t2 = 20.0, 30.0
    rate = (np.log(e[int(t2 / dt)]) - np.log(e[int(t1 / dt)])) / (t2 - t1)
    assert rate == pytest.approx(-0.5, rel=1e-6)
    assert e[-1] < 1e-5


def test_complex_slowest_pair_sets_the_envelope():
    # Slowest pair -0.4 ± 3j: |e| is bounded by C exp(-0.4 t) and not by any faster rate.
    c = coefficients_from_poles([-0.4 + 3j, -0.4 - 3j, -4.0, -6.0])
    dt = 1e-3
    e = np.abs(_rk4_error_trajectory(c, [1.0, 0.0, 0.0, 0.0], dt, 30_000))
    t = dt * np.arange(e.size)
    late = t >= 10.0
    envelope = e[late] * np.exp(0.4 * t[late])
    assert envelope.max() < 10.0
    # The peaks of |e| exp(0.4 t) over the last period are within 1% of those a period before.
    period = 2.0 * np.pi / 3.0
    last = t >= t[-1] - period
    before = (t >= t[-1] - 2 * period) & ~last
    peak_last = (e * np.exp(0.4 * t))[last].max()
    peak_before = (e * np.exp(0.4 * t))[before].max()
    assert peak_last == pytest.approx(peak_before, rel=1e-2)
