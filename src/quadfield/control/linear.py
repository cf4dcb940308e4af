"""Hurwitz gains of the outer linear tracking law from desired poles, report eqs. (18)-(21).

Each output ``y_i`` of relative degree ``r`` is driven by

    v_i = y_d^(r) + sum_{j=0}^{r-1} c_j e^(j),        e = y_d - y,

so the tracking error obeys ``e^(r) + c_{r-1} e^(r-1) + ... + c_0 e = 0``. Its characteristic
polynomial is ``s^r + c_{r-1} s^(r-1) + ... + c_0 = prod_i (s - λ_i)``: choosing the poles λ_i
in the open left half-plane chooses Hurwitz gains and an exponentially decaying error.

Coefficients are always *ascending*: ``coefficients[j] = c_j`` multiplies ``e^(j)``. These are
build-time functions (called once per controller), so they are plain NumPy, not kernels.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

CONJUGATE_RTOL = 1e-9
"""Relative tolerance for recognising complex-conjugate pole pairs and real poles (1)."""

MARGINAL_RTOL = 1e-6
"""A computed root with ``Re(λ) >= -MARGINAL_RTOL |λ|`` counts as on the imaginary axis (1).

Root finding moves roots on the axis by up to ~1e-8 |λ| (repeated pairs), either way, so a
plain ``Re(λ) < 0`` would call some marginally stable polynomials Hurwitz. The price is that
damping ratios below 1e-6 are refused, which no controller wants anyway.
"""


def _as_poles(poles: Sequence[complex] | np.ndarray) -> np.ndarray:
    """The poles as a 1-D complex128 array, rejecting empty, non-finite and RHP sets."""
    poles_c = np.atleast_1d(np.asarray(poles, dtype=np.complex128))
    if poles_c.ndim != 1 or poles_c.size == 0:
        raise ValueError(f"poles: expected a non-empty 1-D sequence, got shape {poles_c.shape}")
    if not np.all(np.isfinite(poles_c)):
        raise ValueError(f"poles: every pole must be finite, got {poles_c}")
    for pole in poles_c:
        if pole.real >= 0.0:
            raise ValueError(
                f"poles: pole {pole} is not in the open left half-plane: "
                "the gains would not be Hurwitz"
            )
    return poles_c


def _is_real(pole: complex) -> bool:
    """Whether a pole's imaginary part is negligible against its magnitude."""
    return abs(pole.imag) <= CONJUGATE_RTOL * abs(pole)


def coefficients_from_poles(poles: Sequence[complex] | np.ndarray) -> np.ndarray:
    """Ascending gains ``c_0..c_{r-1}`` whose error dynamics have the given poles, eqs. (18)-(21).

    ``s^r + c_{r-1} s^(r-1) + ... + c_0 = prod_i (s - λ_i)``.

    Args:
        poles: shape (r,), real or complex poles λ_i in 1/s. Complex poles must come in
            conjugate pairs (to a relative tolerance of 1e-9); all need Re(λ_i) < 0.

    Returns:
        shape (r,) float64, ``c_j`` in 1/s^(r-j).

    Raises:
        ValueError: empty or non-finite poles, a pole with Re >= 0, or an unpaired complex pole.
    """
    poles_c = _as_poles(poles)
    descending = np.ones(1)
    unpaired = list(poles_c)
    while unpaired:
        pole = unpaired.pop(0)
        if _is_real(pole):
            descending = np.polymul(descending, [1.0, -pole.real])
            continue
        tol = CONJUGATE_RTOL * abs(pole)
        match = next((k for k, q in enumerate(unpaired) if abs(q - np.conj(pole)) <= tol), None)
        if match is None:
            raise ValueError(
                f"poles: complex pole {pole} has no conjugate partner {np.conj(pole)}: "
                "the gains would not be real"
            )
        unpaired.pop(match)
        # (s - λ)(s - λ̄) = s² - 2 Re(λ) s + |λ|²
        descending = np.polymul(descending, [1.0, -2.0 * pole.real, abs(pole) ** 2])
    return np.ascontiguousarray(descending[:0:-1], dtype=np.float64)


def _as_coefficients(coefficients: Sequence[float] | np.ndarray) -> np.ndarray:
    """The coefficients as a non-empty 1-D float64 array."""
    coefficients_f = np.atleast_1d(np.asarray(coefficients, dtype=np.float64))
    if coefficients_f.ndim != 1 or coefficients_f.size == 0:
        raise ValueError(
            f"coefficients: expected a non-empty 1-D sequence, got shape {coefficients_f.shape}"
        )
    return coefficients_f


def poles_from_coefficients(coefficients: Sequence[float] | np.ndarray) -> np.ndarray:
    """Roots of the monic polynomial ``s^r + c_{r-1} s^(r-1) + ... + c_0``.

    Args:
        coefficients: shape (r,), ascending ``c_0..c_{r-1}`` (finite).

    Returns:
        shape (r,) complex128, the poles in 1/s (in the order ``numpy.roots`` gives).
    """
    coefficients_f = _as_coefficients(coefficients)
    if not np.all(np.isfinite(coefficients_f)):
        raise ValueError(f"coefficients: every coefficient must be finite, got {coefficients_f}")
    descending = np.concatenate(([1.0], coefficients_f[::-1]))
    return np.roots(descending).astype(np.complex128)


def is_hurwitz(coefficients: Sequence[float] | np.ndarray) -> bool:
    """Whether ``s^r + c_{r-1} s^(r-1) + ... + c_0`` has all roots in the open left half-plane.

    Requires every coefficient > 0 (necessary for Hurwitz) and every computed root with
    ``Re(λ) < -MARGINAL_RTOL |λ|`` (strictly left of the axis beyond root-finding error).
    Non-finite coefficients are not Hurwitz.

    Args:
        coefficients: shape (r,), ascending ``c_0..c_{r-1}``.
    """
    coefficients_f = _as_coefficients(coefficients)
    if not np.all(np.isfinite(coefficients_f)) or not np.all(coefficients_f > 0.0):
        return False
    return not np.any(_marginal_or_unstable(poles_from_coefficients(coefficients_f)))


def _marginal_or_unstable(roots: np.ndarray) -> np.ndarray:
    """Mask of roots on or right of the imaginary axis, to root-finding accuracy."""
    return roots.real >= -MARGINAL_RTOL * np.abs(roots)


def check_hurwitz(coefficients: Sequence[float] | np.ndarray, name: str) -> None:
    """Raise ``ValueError`` naming ``name`` and the offending roots unless the gains are Hurwitz.

    Args:
        coefficients: shape (r,), ascending ``c_0..c_{r-1}``.
        name: what the gains are, for the message (e.g. ``"gains.x"``).
    """
    if is_hurwitz(coefficients):
        return
    coefficients_f = _as_coefficients(coefficients)
    if not np.all(np.isfinite(coefficients_f)):
        raise ValueError(f"{name}: coefficients {coefficients_f} are not all finite")
    roots = poles_from_coefficients(coefficients_f)
    offending = roots[_marginal_or_unstable(roots)]
    detail = f"roots with Re >= 0: {offending}" if offending.size else f"roots {roots}"
    raise ValueError(
        f"{name}: coefficients {coefficients_f} (ascending c_0..c_{coefficients_f.size - 1}) "
        f"are not Hurwitz (need every c_j > 0 and every root in Re < 0); {detail}"
    )
