"""Fixed-step classic Runge–Kutta 4 stages, allocation-free for the compiled loop.

The slopes live in one (4, n) array ``K`` (row s = k_{s+1}), so the loop never rebinds an
array variable per stage (each rebinding would cost reference counting in the hot path).
"""

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def rk4_stage_offset(stage: int, dt: float) -> float:
    """Time offset (s) of RK4 stage 0..3 within a step of ``dt`` (s): 0, dt/2, dt/2, dt."""
    if stage == 0:
        return 0.0
    if stage == 3:
        return dt
    return 0.5 * dt


@njit(cache=True, error_model="numpy", inline="always")
def rk4_stage_state(x: np.ndarray, h: float, K: np.ndarray, stage: int, out: np.ndarray) -> None:
    """State where stage ``stage`` evaluates: ``x`` (stage 0) or ``x + h K[stage-1]``; shapes
    (n,) and (4, n), ``h`` the stage offset (s)."""
    if stage == 0:
        for i in range(x.shape[0]):
            out[i] = x[i]
    else:
        for i in range(x.shape[0]):
            out[i] = x[i] + h * K[stage - 1, i]


@njit(cache=True, error_model="numpy", inline="always")
def rk4_combine(x: np.ndarray, dt: float, K: np.ndarray, out: np.ndarray) -> None:
    """``out = x + dt/6 (k1 + 2 k2 + 2 k3 + k4)``, ``x`` and ``out`` shape (n,), ``K`` (4, n),
    dt in s, without temporaries."""
    for i in range(x.shape[0]):
        out[i] = x[i] + dt / 6.0 * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])
