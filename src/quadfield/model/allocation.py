"""Rotor algebra: eq. (2) and its inverse (eq. 3 corrected, erratum E1)."""

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def inputs_from_forces(F1: float, F2: float, F3: float, F4: float) -> tuple:
    """Eq. (2): rotor forces F1..F4 (N) to the inputs (U1, U2, U3, U4) (N)."""
    return F1 + F2 + F3 + F4, F3 - F1, F4 - F2, F4 + F2 - F3 - F1


@njit(cache=True, error_model="numpy")
def forces_from_inputs(U1: float, U2: float, U3: float, U4: float) -> tuple:
    """Inverse of eq. (2) (E1: the report's eq. 3 is off by 4): (F1, F2, F3, F4) in N.

    Forces may come out negative: the input is then infeasible for real rotors; callers flag it.
    """
    return (
        (U1 - 2.0 * U2 - U4) / 4.0,
        (U1 - 2.0 * U3 + U4) / 4.0,
        (U1 + 2.0 * U2 - U4) / 4.0,
        (U1 + 2.0 * U3 + U4) / 4.0,
    )


@njit(cache=True, error_model="numpy")
def rotor_speeds(forces_N: np.ndarray, thrust_coeff: float) -> np.ndarray:
    """Rotor speeds Omega_i = sqrt(F_i / b) (rad/s), eq. (1); NaN where F_i < 0 (infeasible)."""
    out = np.empty(forces_N.shape[0])
    for i in range(forces_N.shape[0]):
        out[i] = math.sqrt(forces_N[i] / thrust_coeff) if forces_N[i] >= 0.0 else np.nan
    return out
