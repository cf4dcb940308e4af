"""The eq. (4) model, the attitude conventions and angle wrapping (design §1-§2).

``plant_derivative`` is compared against an independent transcription of eq. (4) as printed
in the report (trigonometric entries written out, drag and gyroscopic terms included);
``rotation_WB`` against elementary rotations; ``euler_rates`` against the kinematic identity
dR/dt = R [w_B]x.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadfield.model import state as S
from quadfield.model.dynamics import plant_derivative
from quadfield.model.frames import euler_rates, rotation_WB, wrap_angle
from quadfield.vehicles import load_preset

REPORT = load_preset("report").params
PARAM_VARIANTS = {
    "report": REPORT,
    "drag-gyro": REPORT._replace(
        rotor_speed_sum_rad_s=350.0,
        drag_x=0.3,
        drag_y=0.5,
        drag_z=0.7,
        drag_p=0.02,
        drag_q=0.03,
        drag_r=0.05,
    ),
    "asymmetric": REPORT._replace(
        mass_kg=1.1,
        gravity_m_per_s2=9.78,
        inertia_x_kg_m2=0.012,
        inertia_y_kg_m2=0.019,
        inertia_z_kg_m2=0.027,
        rotor_inertia_kg_m2=6e-5,
        rotor_speed_sum_rad_s=-420.0,
        arm_length_m=0.23,
        yaw_moment_coeff_m=0.017,
        air_density_kg_per_m3=1.1,
        drag_x=0.8,
        drag_y=0.2,
        drag_z=1.3,
        drag_p=0.1,
        drag_q=0.07,
        drag_r=0.2,
    ),
}


def eq4(xs: np.ndarray, U: tuple[float, float, float, float], vp) -> np.ndarray:
    """Eq. (4) of the report, term by term as printed."""
    _, _, _, phi, theta, psi, vx, vy, vz, p, q, r = xs[:12]
    U1, U2, U3, U4 = U
    m, g, rho = vp.mass_kg, vp.gravity_m_per_s2, vp.air_density_kg_per_m3
    Ix, Iy, Iz = vp.inertia_x_kg_m2, vp.inertia_y_kg_m2, vp.inertia_z_kg_m2
    Ir, Om, l, d = (
        vp.rotor_inertia_kg_m2,
        vp.rotor_speed_sum_rad_s,
        vp.arm_length_m,
        vp.yaw_moment_coeff_m,
    )
    sf, cf = math.sin(phi), math.cos(phi)
    st_, ct = math.sin(theta), math.cos(theta)
    sp_, cp = math.sin(psi), math.cos(psi)
    speed = math.sqrt(vx**2 + vy**2 + vz**2)
    rate = math.sqrt(p**2 + q**2 + r**2)
    return np.array(
        [
            vx,
            vy,
            vz,
            p + sf * math.tan(theta) * q + cf * math.tan(theta) * r,
            cf * q - sf * r,
            sf / ct * q + cf / ct * r,
            -1 / (2 * m) * rho * vp.drag_x * vx * speed + 1 / m * (sf * sp_ + cf * cp * st_) * U1,
            -1 / (2 * m) * rho * vp.drag_y * vy * speed + 1 / m * (cf * sp_ * st_ - cp * sf) * U1,
            -1 / (2 * m) * rho * vp.drag_z * vz * speed - g + 1 / m * cf * ct * U1,
            (Iy - Iz) / Ix * q * r
            - 1 / (2 * Ix) * rho * vp.drag_p * p * rate
            + Ir / Ix * q * Om
            + l / Ix * U2,
            (Iz - Ix) / Iy * p * r
            - 1 / (2 * Iy) * rho * vp.drag_q * q * rate
            - Ir / Iy * p * Om
            + l / Iy * U3,
            (Ix - Iy) / Iz * p * q - 1 / (2 * Iz) * rho * vp.drag_r * r * rate + d / Iz * U4,
        ]
    )


def _random_case(rng: np.random.Generator):
    xs = np.empty(S.N_PLANT)
    xs[S.X : S.Z + 1] = rng.uniform(-20.0, 20.0, 3)
    xs[S.PHI] = rng.uniform(-1.2, 1.2)
    xs[S.THETA] = rng.uniform(-1.2, 1.2)
    xs[S.PSI] = rng.uniform(-math.pi, math.pi)
    xs[S.VX : S.VZ + 1] = rng.uniform(-8.0, 8.0, 3)
    xs[S.P : S.R + 1] = rng.uniform(-4.0, 4.0, 3)
    U = (rng.uniform(0.0, 25.0), rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0))
    return xs, (*U, rng.uniform(-5.0, 5.0) * 10.0 ** rng.integers(0, 7))


def _cases():
    rng = np.random.default_rng(4)
    cases = []
    for name, vp in PARAM_VARIANTS.items():
        for k in range(12):
            xs, U = _random_case(rng)
            cases.append(pytest.param(xs, U, vp, id=f"{name}-{k}"))
    return cases


@pytest.mark.parametrize(("xs", "U", "vp"), _cases())
def test_plant_derivative_matches_eq4(xs, U, vp):
    out = np.full(S.N_PLANT, np.nan)
    plant_derivative(xs, *U, vp, out)
    expected = eq4(xs, U, vp)
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


def test_plant_derivative_reads_only_the_plant_part_of_an_extended_state():
    rng = np.random.default_rng(11)
    xs, U = _random_case(rng)
    vp = PARAM_VARIANTS["drag-gyro"]
    extended = np.concatenate([xs, [123.0, -45.0]])
    out12 = np.empty(S.N_PLANT)
    out14 = np.full(S.N_EXTENDED, 7.0)
    plant_derivative(xs, *U, vp, out12)
    plant_derivative(extended, *U, vp, out14)
    np.testing.assert_array_equal(out14[: S.N_PLANT], out12)
    np.testing.assert_array_equal(out14[S.N_PLANT :], 7.0)


def test_hover_is_an_equilibrium():
    for vp in PARAM_VARIANTS.values():
        xs = np.zeros(S.N_PLANT)
        xs[S.X : S.Z + 1] = [1.0, -2.0, 7.0]
        xs[S.PSI] = 0.8
        out = np.full(S.N_PLANT, np.nan)
        plant_derivative(xs, vp.mass_kg * vp.gravity_m_per_s2, 0.0, 0.0, 0.0, vp, out)
        np.testing.assert_allclose(out, 0.0, atol=1e-15)


def test_drag_opposes_velocity_and_scales_with_speed_squared():
    vp = PARAM_VARIANTS["asymmetric"]
    xs = np.zeros(S.N_PLANT)
    hover = vp.mass_kg * vp.gravity_m_per_s2
    direction = np.array([0.6, -0.8, 0.0])
    acc = []
    for speed in (1.0, 2.0):
        xs[S.VX : S.VZ + 1] = speed * direction
        out = np.empty(S.N_PLANT)
        plant_derivative(xs, hover, 0.0, 0.0, 0.0, vp, out)
        acc.append(out[S.VX : S.VZ + 1].copy())
    assert np.all(acc[0][:2] * direction[:2] < 0)
    np.testing.assert_allclose(acc[1], 4.0 * acc[0], rtol=1e-13, atol=1e-15)
    coeffs = np.array([vp.drag_x, vp.drag_y, vp.drag_z])
    expected = -0.5 * vp.air_density_kg_per_m3 * coeffs * direction * 1.0 / vp.mass_kg
    np.testing.assert_allclose(acc[0], expected, rtol=1e-13, atol=1e-15)


def _elementary(phi: float, theta: float, psi: float) -> np.ndarray:
    c, s = math.cos, math.sin
    Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


angle = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(angle, angle, angle)
def test_rotation_is_rz_ry_rx_and_orthonormal(phi, theta, psi):
    R = rotation_WB(phi, theta, psi)
    assert R.shape == (3, 3)
    np.testing.assert_allclose(R, _elementary(phi, theta, psi), atol=1e-15)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)


def test_rotation_axes_of_single_angles():
    # a positive roll tips the body y axis up, a positive pitch tips the body x axis down
    Rr = rotation_WB(0.3, 0.0, 0.0)
    np.testing.assert_allclose(Rr @ [0, 1, 0], [0, math.cos(0.3), math.sin(0.3)], atol=1e-15)
    Rp = rotation_WB(0.0, 0.3, 0.0)
    np.testing.assert_allclose(Rp @ [1, 0, 0], [math.cos(0.3), 0, -math.sin(0.3)], atol=1e-15)
    Ry = rotation_WB(0.0, 0.0, 0.3)
    np.testing.assert_allclose(Ry @ [1, 0, 0], [math.cos(0.3), math.sin(0.3), 0], atol=1e-15)


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


rate = st.floats(-5.0, 5.0, allow_nan=False)
tilt = st.floats(-1.3, 1.3, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(tilt, tilt, angle, rate, rate, rate)
def test_euler_rates_satisfy_rdot_equals_r_hat_omega(phi, theta, psi, p, q, r):
    rates = np.array(euler_rates(phi, theta, p, q, r))
    angles = np.array([phi, theta, psi])
    h = 1e-6
    R_plus = rotation_WB(*(angles + h * rates))
    R_minus = rotation_WB(*(angles - h * rates))
    R_dot = (R_plus - R_minus) / (2 * h)
    expected = rotation_WB(phi, theta, psi) @ _hat(np.array([p, q, r]))
    scale = 1.0 + np.abs(rates).max()
    np.testing.assert_allclose(R_dot, expected, atol=1e-7 * scale**3)


def test_euler_rates_do_not_depend_on_yaw_and_blow_up_at_pitch_90():
    # the kinematics has no psi argument: check the identity at several yaws with one call
    phi, theta, p, q, r = 0.4, -0.7, 0.3, -1.1, 0.8
    rates = np.array(euler_rates(phi, theta, p, q, r))
    for psi in (-2.0, 0.0, 1.3):
        h = 1e-6
        angles = np.array([phi, theta, psi])
        R_dot = (rotation_WB(*(angles + h * rates)) - rotation_WB(*(angles - h * rates))) / (2 * h)
        np.testing.assert_allclose(
            R_dot, rotation_WB(phi, theta, psi) @ _hat(np.array([p, q, r])), atol=1e-8
        )
    assert abs(euler_rates(0.1, math.pi / 2 - 1e-9, 0.0, 1.0, 0.0)[2]) > 1e7


def _ulps(a: float) -> float:
    """Rounding slack of a - 2 pi k for an angle of size |a|: a few ulps."""
    return 8 * math.ulp(max(abs(a), 2 * math.pi))


@settings(max_examples=500, deadline=None)
@given(st.floats(-1e4, 1e4, allow_nan=False))
def test_wrap_angle_range_and_equivalence(a):
    w = wrap_angle(a)
    slack = _ulps(a)
    assert -math.pi - slack < w <= math.pi + slack
    turns = (a - w) / (2 * math.pi)
    assert abs(turns - round(turns)) <= slack
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e4 * slack)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e4 * slack)


@given(st.floats(-math.pi + 1e-12, math.pi, allow_nan=False))
def test_wrap_angle_is_identity_inside_the_range(a):
    assert wrap_angle(a) == a


@pytest.mark.parametrize(
    ("a", "expected"),
    [
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi, math.pi),
        (-3 * math.pi, math.pi),
        (0.0, 0.0),
        (2 * math.pi, 0.0),
        (-2 * math.pi, 0.0),
        (7.0, 7.0 - 2 * math.pi),
        (-7.0, -7.0 + 2 * math.pi),
        (100.0, 100.0 - 32 * math.pi),
    ],
)
def test_wrap_angle_values(a, expected):
    assert wrap_angle(a) == pytest.approx(expected, abs=1e-13)
    assert -math.pi < wrap_angle(a) <= math.pi


@pytest.mark.parametrize("a", [math.nextafter(-math.pi, 0.0), -11 * math.pi, 13 * math.pi])
def test_wrap_angle_stays_in_range_where_the_quotient_rounds(a):
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    if -math.pi < a <= math.pi:
        assert w == a
