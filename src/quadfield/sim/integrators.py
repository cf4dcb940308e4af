"""Fixed-step classic Runge–Kutta 4, allocation-free, for any system with a derivative.

``rk4(derivative)`` is the step of ``dx/dt = derivative(system, t, x)`` (design §11) for any
system record; its single call of the derivative is inlined once (the four stages run in a
loop), which keeps the compiled loop small. The slopes live in one (4, n) array ``work.K``
(row s = k_{s+1}), so no array variable is rebound per stage.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit


class Rk4Work(NamedTuple):
    """Work arrays of the RK4 step for n states."""

    K: np.ndarray
    """(4, n) the slopes k1..k4."""
    xs: np.ndarray
    """(n,) the state where a stage evaluates."""
    deriv: np.ndarray
    """(n,) the derivative a stage returns."""


def rk4_work(n: int) -> Rk4Work:
    """Fresh work arrays for the RK4 step on n states: K (4, n), xs (n,), deriv (n,)."""
    return Rk4Work(np.zeros((4, n)), np.zeros(n), np.zeros(n))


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


def rk4(derivative: Any) -> Any:
    """The RK4 step of the system whose derivative is ``derivative(system, t (s), x (n,),
    out (n,), first) -> status (int)`` (``first``: the step's first stage).

    Returns ``step(system, t, x, dt, work, xn) -> (status of the first stage, first non-zero
    status of any stage)``: one step from ``x`` (n,) at ``t`` (s) over ``dt`` (s) into ``xn``
    (n,), with ``work`` an ``Rk4Work``. A stage whose status is not 0 still writes its
    derivative (the system decides what; the closed loop writes zeros). Compiled code inlines
    ``derivative`` once (the four stages run in a loop), which keeps the compiled loop small;
    ``derivative`` must be compiled with ``inline="always"`` or be a plain function."""
    f = (
        derivative
        if hasattr(derivative, "py_func")
        else njit(error_model="numpy", inline="always")(derivative)
    )

    def step(system, t, x, dt, work, xn):
        K, xs, deriv = work.K, work.xs, work.deriv
        status_first = 0
        status_any = 0
        for stage in range(4):
            h = rk4_stage_offset(stage, dt)
            rk4_stage_state(x, h, K, stage, xs)
            status = f(system, t + h, xs, deriv, stage == 0)
            for i in range(x.shape[0]):
                K[stage, i] = deriv[i]
            if stage == 0:
                status_first = status
            if status != 0 and status_any == 0:
                status_any = status
        rk4_combine(x, dt, K, xn)
        return status_first, status_any

    return njit(error_model="numpy", inline="always")(step)
