"""Feedback linearization with dynamic extension against a symbolic derivation (design §3).

The extended system is built in sympy from eq. (4) (drag-free, with the gyroscopic Omega_m
terms) and eq. (15) (U1' = eta, eta' = U1~). Lie derivatives of the outputs [x, y, z, psi]
give the output derivatives, the drift l(x) and the decoupling matrix J~(x); the numeric
kernels are compared against them on random states and parameter sets.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
import sympy as sp

from quadfield.control.feedback_linearization import (
    FL_OK,
    FL_SINGULAR_PITCH,
    FL_SINGULAR_ROLL,
    FL_SINGULAR_THRUST,
    decoupling_matrix,
    determinant_formula,
    highest_output_derivatives,
    linearizing_inputs,
    output_derivatives,
    singularity,
)
from quadfield.model import state as S
from quadfield.vehicles import load_preset

REPORT = load_preset("report").params
PARAM_VARIANTS = {
    "report": REPORT,
    "gyroscopic": REPORT._replace(rotor_speed_sum_rad_s=400.0),
    "asymmetric": REPORT._replace(
        mass_kg=1.2,
        inertia_x_kg_m2=0.011,
        inertia_y_kg_m2=0.017,
        inertia_z_kg_m2=0.031,
        rotor_inertia_kg_m2=6e-5,
        rotor_speed_sum_rad_s=-250.0,
        arm_length_m=0.23,
        yaw_moment_coeff_m=0.02,
        gravity_m_per_s2=9.7,
    ),
}
N_STATES = 21


class Symbolic:
    """The symbolic extended model and its Lie derivatives, lambdified once."""

    def __init__(self) -> None:
        names = "x y z phi theta psi v_x v_y v_z p q r U1 eta"
        self.state = sp.symbols(names, real=True)
        x, y, z, phi, theta, psi, vx, vy, vz, p, q, r, U1, eta = self.state
        self.params = sp.symbols("m g I_x I_y I_z I_r Omega_m l d", positive=True)
        m, g, Ix, Iy, Iz, Ir, Om, l, d = self.params
        self.phi, self.theta, self.U1 = phi, theta, U1

        cf, sf = sp.cos(phi), sp.sin(phi)
        ct, st = sp.cos(theta), sp.sin(theta)
        cp, spsi = sp.cos(psi), sp.sin(psi)
        Rx = sp.Matrix([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
        Ry = sp.Matrix([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
        Rz = sp.Matrix([[cp, -spsi, 0], [spsi, cp, 0], [0, 0, 1]])
        R = Rz * Ry * Rx
        acc = R[:, 2] * U1 / m - sp.Matrix([0, 0, g])
        drift = sp.Matrix(
            [
                vx,
                vy,
                vz,
                p + sf * sp.tan(theta) * q + cf * sp.tan(theta) * r,
                cf * q - sf * r,
                (sf * q + cf * r) / ct,
                acc[0],
                acc[1],
                acc[2],
                (Iy - Iz) / Ix * q * r + Ir / Ix * q * Om,
                (Iz - Ix) / Iy * p * r - Ir / Iy * p * Om,
                (Ix - Iy) / Iz * p * q,
                eta,
                0,
            ]
        )
        inputs = sp.zeros(14, 4)  # columns: U1~, U2, U3, U4
        inputs[S.ETA, 0] = 1
        inputs[S.P, 1] = l / Ix
        inputs[S.Q, 2] = l / Iy
        inputs[S.R, 3] = d / Iz
        X = sp.Matrix(self.state)

        def lie_f(h):
            return (sp.Matrix([h]).jacobian(X) * drift)[0]

        def lie_g(h):
            return list(sp.Matrix([h]).jacobian(X) * inputs)

        chains = []
        for output, degree in ((x, 4), (y, 4), (z, 4), (psi, 2)):
            chain = [output]
            for _ in range(degree - 1):
                chain.append(lie_f(chain[-1]))
            chains.append(chain)
        self.chains = chains
        self.lie_g = lie_g
        self.l = sp.Matrix([lie_f(chain[-1]) for chain in chains])
        self.J = sp.Matrix([lie_g(chain[-1]) for chain in chains])
        self.det = self.J.det(method="berkowitz")

        args = (*self.state, *self.params)
        derivs = [chains[i][k] for i in range(3) for k in range(4)] + chains[3]
        self._derivs = sp.lambdify(args, derivs, modules="math", cse=True)
        self._l = sp.lambdify(args, list(self.l), modules="math", cse=True)
        self._J = sp.lambdify(args, list(self.J), modules="math", cse=True)

    @staticmethod
    def _param_values(vp) -> tuple[float, ...]:
        return (
            vp.mass_kg,
            vp.gravity_m_per_s2,
            vp.inertia_x_kg_m2,
            vp.inertia_y_kg_m2,
            vp.inertia_z_kg_m2,
            vp.rotor_inertia_kg_m2,
            vp.rotor_speed_sum_rad_s,
            vp.arm_length_m,
            vp.yaw_moment_coeff_m,
        )

    def output_derivatives(self, xs, vp) -> tuple[np.ndarray, np.ndarray]:
        """(3, 4) position rows, orders 0..3, and (2,) yaw orders 0..1."""
        values = self._derivs(*xs, *self._param_values(vp))
        return np.array(values[:12]).reshape(3, 4), np.array(values[12:])

    def drift_and_matrix(self, xs, vp) -> tuple[np.ndarray, np.ndarray]:
        """l (4,) and J~ (4, 4)."""
        args = (*xs, *self._param_values(vp))
        return np.array(self._l(*args)), np.array(self._J(*args)).reshape(4, 4)

    def determinant(self, xs, vp) -> float:
        """det of the symbolic J~ at xs, in 40-digit arithmetic (the expanded symbolic
        determinant loses digits to cancellation in floating point)."""
        _, J = self.drift_and_matrix(xs, vp)
        with mpmath.workdps(40):
            return float(mpmath.det(mpmath.matrix(J.tolist())))


@pytest.fixture(scope="module")
def sym() -> Symbolic:
    return Symbolic()


def random_state(rng: np.random.Generator) -> np.ndarray:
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


def _cases():
    rng = np.random.default_rng(20110615)
    names = list(PARAM_VARIANTS)
    cases = []
    for k in range(N_STATES):
        name = names[k % len(names)]
        cases.append(pytest.param(random_state(rng), PARAM_VARIANTS[name], id=f"{name}-{k}"))
    return cases


CASES = _cases()


def _assert_columns_close(actual: np.ndarray, expected: np.ndarray, rtol: float) -> None:
    """Entry-wise closeness, with an absolute floor scaled to each column's magnitude."""
    scale = np.maximum(np.abs(expected).max(axis=0), 1e-300)
    np.testing.assert_allclose(actual / scale, expected / scale, rtol=rtol, atol=rtol)


def test_relative_degrees_are_4_4_4_2(sym):
    for chain in sym.chains:
        for h in chain[:-1]:
            assert all(sp.simplify(e) == 0 for e in sym.lie_g(h))
    # every output's last chain entry sees an input
    assert all(any(e != 0 for e in row) for row in sym.J.tolist())


def test_symbolic_determinant_simplifies_to_the_closed_form(sym):
    m, g, Ix, Iy, Iz, Ir, Om, l, d = sym.params
    expected = sym.U1**2 * d * l**2 * sp.cos(sym.phi) / (Ix * Iy * Iz * m**3 * sp.cos(sym.theta))
    reduced = sp.trigsimp(sp.factor(sp.expand(sym.det)))
    assert sp.simplify(reduced - expected) == 0
    # neither gravity nor the gyroscopic terms enter the determinant
    assert not reduced.has(g, Ir, Om)


@pytest.mark.parametrize(("xs", "vp"), CASES)
def test_output_derivatives_match_lie_derivatives(sym, xs, vp):
    out = np.full((4, 4), np.nan)
    output_derivatives(xs, vp, out)
    position, yaw = sym.output_derivatives(xs, vp)
    np.testing.assert_allclose(out[:3], position, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[3, :2], yaw, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out[3, 2:], 0.0)


@pytest.mark.parametrize(("xs", "vp"), CASES)
def test_decoupling_matrix_and_drift_match_symbolic(sym, xs, vp):
    J, drift = decoupling_matrix(xs, vp)
    drift_sym, J_sym = sym.drift_and_matrix(xs, vp)
    _assert_columns_close(J, J_sym, rtol=1e-12)
    np.testing.assert_allclose(drift, drift_sym, rtol=1e-10, atol=1e-10 * np.abs(drift_sym).max())


@pytest.mark.parametrize(("xs", "vp"), CASES)
def test_determinant_formula_matches_symbolic_det(sym, xs, vp):
    det_sym = sym.determinant(xs, vp)
    assert determinant_formula(xs, vp) == pytest.approx(det_sym, rel=1e-13)
    J, _ = decoupling_matrix(xs, vp)
    assert _det(J) == pytest.approx(det_sym, rel=1e-9)


@pytest.mark.parametrize(("xs", "vp"), CASES)
def test_forward_map_is_affine_with_symbolic_terms(sym, xs, vp):
    rng = np.random.default_rng(int(abs(xs[S.U1]) * 1e6))
    drift_sym, J_sym = sym.drift_and_matrix(xs, vp)
    for _ in range(3):
        u = rng.uniform(-50.0, 50.0, 4) * np.array([1.0, 1.0, 1.0, 1.0 / vp.yaw_moment_coeff_m])
        expected = drift_sym + J_sym @ u
        got = np.array(highest_output_derivatives(xs, *u, vp))
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize(("xs", "vp"), CASES)
def test_linearizing_inputs_give_the_commanded_derivatives(sym, xs, vp):
    rng = np.random.default_rng(int(abs(xs[S.ETA]) * 1e6))
    drift_sym, J_sym = sym.drift_and_matrix(xs, vp)
    for _ in range(3):
        v = rng.uniform(-20.0, 20.0, 4)
        u = np.array(linearizing_inputs(xs, *v, vp))
        # the inputs solve J~ u = v - l of the symbolic system
        np.testing.assert_allclose(u, np.linalg.solve(J_sym, v - drift_sym), rtol=1e-8)
        np.testing.assert_allclose(J_sym @ u + drift_sym, v, rtol=0, atol=1e-8)
        # and the forward map of the code closes the loop exactly
        np.testing.assert_allclose(highest_output_derivatives(xs, *u, vp), v, rtol=0, atol=1e-8)


MIN_THRUST, MIN_COS = 1e-3, 1e-3


def _state(**values) -> np.ndarray:
    xs = np.zeros(S.N_EXTENDED)
    xs[S.U1] = 6.0
    for name, value in values.items():
        xs[getattr(S, name)] = value
    return xs


@pytest.mark.parametrize(
    ("values", "expected"),
    [
        ({"U1": 0.0}, FL_SINGULAR_THRUST),
        ({"U1": -3.0}, FL_SINGULAR_THRUST),
        ({"U1": MIN_THRUST}, FL_SINGULAR_THRUST),
        ({"U1": float("nan")}, FL_SINGULAR_THRUST),
        ({"U1": 2 * MIN_THRUST}, FL_OK),
        ({"PHI": math.pi / 2}, FL_SINGULAR_ROLL),
        ({"PHI": -math.pi / 2}, FL_SINGULAR_ROLL),
        ({"PHI": math.pi / 2 - 1e-4}, FL_SINGULAR_ROLL),
        ({"PHI": math.pi / 2 - 1e-2}, FL_OK),
        ({"PHI": math.pi}, FL_OK),
        ({"THETA": math.pi / 2}, FL_SINGULAR_PITCH),
        ({"THETA": -math.pi / 2}, FL_SINGULAR_PITCH),
        ({"THETA": 3 * math.pi / 2}, FL_SINGULAR_PITCH),
        ({"THETA": -math.pi / 2 + 1e-2}, FL_OK),
        ({"U1": 0.0, "PHI": math.pi / 2}, FL_SINGULAR_THRUST),
        ({"PHI": math.pi / 2, "THETA": math.pi / 2}, FL_SINGULAR_ROLL),
    ],
)
def test_singularity_flags(values, expected):
    assert singularity(_state(PSI=0.3, P=0.2, Q=-0.1, **values), MIN_THRUST, MIN_COS) == expected


@pytest.mark.parametrize(("xs", "vp"), CASES)
def test_regular_states_are_not_flagged(xs, vp):
    assert singularity(xs, MIN_THRUST, MIN_COS) == FL_OK


def _det(J: np.ndarray) -> float:
    """det J~, computed with unit-norm columns (the inputs' scales differ by ~1e6)."""
    norms = np.linalg.norm(J, axis=0)
    return float(np.linalg.det(J / norms) * np.prod(norms))


def _scaled_rank(J: np.ndarray, column_scale: np.ndarray) -> int:
    """Rank of J~ with its columns divided by fixed input scales (those of a regular state)."""
    return int(np.linalg.matrix_rank(J / column_scale, tol=1e-9))


@pytest.mark.parametrize("vp", PARAM_VARIANTS.values(), ids=PARAM_VARIANTS.keys())
def test_decoupling_matrix_is_singular_at_zero_thrust_and_roll_90(sym, vp):
    base = random_state(np.random.default_rng(7))
    J, _ = decoupling_matrix(base, vp)
    column_scale = np.linalg.norm(J, axis=0)
    assert _scaled_rank(J, column_scale) == 4
    for values in ({"U1": 0.0}, {"PHI": math.pi / 2}, {"PHI": -math.pi / 2}):
        xs = base.copy()
        for name, value in values.items():
            xs[getattr(S, name)] = value
        J, _ = decoupling_matrix(xs, vp)
        assert _scaled_rank(J, column_scale) < 4, values
        assert abs(sym.determinant(xs, vp)) < 1e-15 * abs(sym.determinant(base, vp))
    # the determinant vanishes like U1^2 and like cos(phi) on the way there
    det_ref = _det(decoupling_matrix(base, vp)[0])
    for eps in (1e-2, 1e-4):
        xs = base.copy()
        xs[S.U1] = eps * base[S.U1]
        assert _det(decoupling_matrix(xs, vp)[0]) == pytest.approx(eps**2 * det_ref, rel=1e-8)
        xs = base.copy()
        xs[S.PHI] = math.acos(eps * math.cos(base[S.PHI]))
        assert _det(decoupling_matrix(xs, vp)[0]) == pytest.approx(eps * det_ref, rel=1e-8)
