"""Noise on a signal of a run: the band of its fast part (design §5.8, the report's fig. 5).

The report saw "numerical noise" on the yaw rate of its Gazebo runs. Here a signal's fast part
is what is left after a centred moving average over ``window_s`` (a flight's own motion is slow
against it), and its band is a high percentile of that residual's magnitude: ``± band`` holds
that share of the samples, the way one reads a band off a plot.
"""

from __future__ import annotations

import math

import numpy as np

from quadfield.sim.result import Result

BAND_WINDOW_S = 0.5
"""Width of the moving average that the fast part is measured against (s)."""
BAND_PERCENTILE = 99.0
"""Share of the samples within ``± band`` (%)."""


def yaw_rate(result: Result) -> np.ndarray:
    """The yaw rate psi' (rad/s) of every row, from the body rates and the attitude (eq. 4's
    Euler kinematics): (q sin(phi) + r cos(phi)) / cos(theta), shape (n,)."""
    phi, theta = result.signal("phi"), result.signal("theta")
    return (result.signal("q") * np.sin(phi) + result.signal("r") * np.cos(phi)) / np.cos(theta)


def fast_part(t_s: np.ndarray, signal: np.ndarray, window_s: float = BAND_WINDOW_S) -> np.ndarray:
    """``signal`` (n,) minus its centred moving average over ``window_s`` (s), on the uniform
    times ``t_s`` (n,) (s); the ends, where the window does not fit, are NaN."""
    t_s, signal = np.asarray(t_s, float), np.asarray(signal, float)
    if t_s.shape != signal.shape or t_s.ndim != 1:
        raise ValueError("times and signal must be 1-D arrays of the same length")
    if t_s.size < 3:
        return np.full(signal.shape, np.nan)
    step = float(np.median(np.diff(t_s)))
    half = max(1, round(0.5 * window_s / step))
    width = 2 * half + 1
    out = np.full(signal.shape, np.nan)
    if signal.size < width:
        return out
    sums = np.cumsum(np.concatenate([[0.0], signal]))
    mean = (sums[width:] - sums[:-width]) / width
    out[half : signal.size - half] = signal[half : signal.size - half] - mean
    return out


def band(
    t_s: np.ndarray,
    signal: np.ndarray,
    skip_s: float = 1.0,
    window_s: float = BAND_WINDOW_S,
    percentile: float = BAND_PERCENTILE,
) -> float:
    """Half-width of the band of ``signal``'s fast part (its units): the ``percentile`` of
    |signal - its moving average over window_s (s)| after the first ``skip_s`` (s). NaN when
    nothing is left to measure."""
    fast = fast_part(t_s, signal, window_s)
    keep = (np.asarray(t_s) >= skip_s) & np.isfinite(fast)
    if not keep.any():
        return math.nan
    return float(np.percentile(np.abs(fast[keep]), percentile))
