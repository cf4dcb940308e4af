"""analysis.noise: the fast part and band of a signal, and the yaw rate of a run, against
closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadfield
from quadfield.analysis import band, fast_part, yaw_rate
from quadfield.model.frames import attitude_trig, euler_rates_from_trig


@settings(max_examples=50, deadline=None)
@given(st.floats(0.01, 10.0), st.floats(8.0, 40.0), st.floats(-5.0, 5.0), st.floats(-1, 1))
def test_the_band_of_a_fast_sine_on_a_slow_trend_is_its_amplitude(amplitude, hz, slope, bias):
    """The moving mean over 0.5 s (a whole number of the sine's periods, ±1 sample) removes
    the sine and keeps a linear trend, so the fast part is the sine; the 99th percentile of
    |A sin| is A sin(0.99 pi/2)."""
    hz = round(hz * 0.5) / 0.5  # whole periods in the window
    t = np.arange(0.0, 20.0, 1e-3)
    signal = bias + slope * t + amplitude * np.sin(2 * math.pi * hz * t + 0.3)
    fast = fast_part(t, signal)
    inner = np.isfinite(fast)
    assert inner.sum() == t.size - 500
    np.testing.assert_allclose(
        fast[inner], (signal - bias - slope * t)[inner], atol=0.01 * amplitude
    )
    expected = amplitude * math.sin(0.99 * math.pi / 2)
    assert band(t, signal) == pytest.approx(expected, rel=0.01)


def test_the_band_of_white_noise_is_its_99th_percentile():
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 100.0, 1e-2)
    sigma = 0.07
    signal = 3.0 + sigma * rng.standard_normal(t.size)
    width = 51  # 0.5 s at 10 ms: the mean of 51 samples takes 1/51 of the variance out
    expected = 2.5758293 * sigma * math.sqrt(1 - 1 / width)
    assert band(t, signal) == pytest.approx(expected, rel=0.05)


def test_the_band_needs_samples_and_skips_the_start():
    t = np.arange(0.0, 2.0, 1e-2)
    assert math.isnan(band(t[:10], np.ones(10)))
    assert math.isnan(band(t, np.sin(t), skip_s=5.0))
    signal = np.where(t < 1.0, 50.0 * np.sin(40 * t), 0.0)
    assert band(t, signal, skip_s=1.5) == 0.0
    with pytest.raises(ValueError):
        fast_part(t, np.ones(3))


def test_the_yaw_rate_of_a_run_is_the_euler_kinematics_of_its_rates():
    res = quadfield.simulate(quadfield.load_scenario("report-sim2-figures", ["duration_s=8"]))
    ours = yaw_rate(res)
    for i in range(0, len(res.t), 37):
        tr = attitude_trig(res.phi[i], res.theta[i], res.psi[i])
        _, _, psi_dot = euler_rates_from_trig(tr, res.p[i], res.q[i], res.r[i])
        assert ours[i] == pytest.approx(psi_dot, abs=1e-12)
    # and the derivative of psi itself, by central differences of the 10 ms rows
    central = (res.psi[2:] - res.psi[:-2]) / (res.t[2:] - res.t[:-2])
    np.testing.assert_allclose(ours[1:-1], central, atol=1e-2)  # O(dt^2 psi''')
