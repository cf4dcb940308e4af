"""Fixed-step classic Runge–Kutta 4 stages, allocation-free for the compiled loop."""

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def rk4_combine(x: np.ndarray, dt: float, k1, k2, k3, k4, out: np.ndarray) -> None:
    """``out = x + dt/6 (k1 + 2 k2 + 2 k3 + k4)``, all shape (n,), dt in s, without temporaries
    (the loop's hot path)."""
    for i in range(x.shape[0]):
        out[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, error_model="numpy", inline="always")
def axpy(x: np.ndarray, a: float, k: np.ndarray, out: np.ndarray) -> None:
    """``out = x + a k`` elementwise, shape (n,), ``a`` a step in s (a stage argument of RK4)."""
    for i in range(x.shape[0]):
        out[i] = x[i] + a * k[i]
