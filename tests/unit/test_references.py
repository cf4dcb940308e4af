"""Reference trajectories against sympy closed forms, finite differences and their own specs."""

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from quadfield.control.references import (
    REF_CIRCLE,
    REF_PIECEWISE_POLY,
    Reference,
    circle,
    evaluate_reference,
    hold,
    line,
    waypoints,
)

evaluate_python = getattr(evaluate_reference, "py_func", evaluate_reference)

WAYPOINTS = np.array(
    [
        [0.0, 0.0, 1.0, 0.0],
        [2.0, 1.0, 2.0, 0.5],
        [3.0, 3.0, 2.5, 1.0],
        [1.0, 4.0, 2.0, -0.5],
    ]
)
WAYPOINT_TIMES_S = np.array([0.0, 2.0, 3.5, 6.0])


def examples() -> dict[str, Reference]:
    """One reference of every builder, with non-trivial starts and phases."""
    return {
        "hold": hold([1.0, -2.0, 3.0], 0.7),
        "line": line(
            [1.0, 2.0, 3.0],
            [4.0, -2.0, 5.0],
            start_yaw_rad=0.3,
            end_yaw_rad=-1.2,
            t_start_s=1.5,
            duration_s=4.0,
        ),
        "circle": circle([1.0, 2.0, 3.0], 2.0, 5.0, yaw_rad=0.4, phase_rad=0.3, t_start_s=1.0),
        "waypoints": waypoints(WAYPOINTS, WAYPOINT_TIMES_S),
    }


def _sympy_derivatives(expressions, t_symbol, times_s):
    """(len(times), 4, 5) derivatives 0..4 of the 4 closed-form outputs, by sympy."""
    out = np.zeros((len(times_s), 4, 5))
    for i, expression in enumerate(expressions):
        for k in range(5):
            f = sp.lambdify(t_symbol, sp.diff(expression, t_symbol, k), "numpy")
            out[:, i, k] = [float(f(t)) for t in times_s]
    return out


def test_smooth_step_has_zero_derivatives_1_to_4_at_both_ends():
    u = sp.symbols("u")
    s = 126 * u**5 - 420 * u**6 + 540 * u**7 - 315 * u**8 + 70 * u**9
    assert s.subs(u, 0) == 0
    assert s.subs(u, 1) == 1
    for k in range(1, 5):
        assert sp.diff(s, u, k).subs(u, 0) == 0
        assert sp.diff(s, u, k).subs(u, 1) == 0


def test_line_matches_sympy_closed_form():
    t = sp.symbols("t")
    t0, T = 1.5, 4.0
    start = np.array([1.0, 2.0, 3.0, 0.3])
    end = np.array([4.0, -2.0, 5.0, -1.2])
    u = (t - sp.Float(t0)) / sp.Float(T)
    s = 126 * u**5 - 420 * u**6 + 540 * u**7 - 315 * u**8 + 70 * u**9
    expressions = [sp.Float(a) + sp.Float(b - a) * s for a, b in zip(start, end, strict=True)]
    times_s = np.linspace(t0, t0 + T, 23)[:-1]
    expected = _sympy_derivatives(expressions, t, times_s)
    ref = examples()["line"]
    for n, t_s in enumerate(times_s):
        np.testing.assert_allclose(ref.evaluate(t_s), expected[n], rtol=1e-10, atol=1e-12)


def test_circle_matches_sympy_closed_form():
    t = sp.symbols("t")
    cx, cy, cz, R, period, phase, yaw, t0 = 1.0, 2.0, 3.0, 2.0, 5.0, 0.3, 0.4, 1.0
    theta = 2 * sp.pi / period * (t - t0) + phase
    expressions = [
        cx + R * sp.cos(theta),
        cy + R * sp.sin(theta),
        sp.Float(cz) + 0 * t,
        yaw + 0 * t,
    ]
    times_s = np.linspace(t0, t0 + 2.5 * period, 31)
    expected = _sympy_derivatives(expressions, t, times_s)
    ref = examples()["circle"]
    assert ref.kind == REF_CIRCLE
    for n, t_s in enumerate(times_s):
        np.testing.assert_allclose(ref.evaluate(t_s), expected[n], rtol=1e-12, atol=1e-12)


def test_circle_holds_its_first_point_before_the_start():
    ref = examples()["circle"]
    start = ref.evaluate(1.0)
    for t_s in [-100.0, 0.0, 0.999]:
        out = ref.evaluate(t_s)
        np.testing.assert_array_equal(out[:, 0], start[:, 0])
        np.testing.assert_array_equal(out[:, 1:], 0.0)
    np.testing.assert_allclose(
        start[:, 0], [1.0 + 2.0 * np.cos(0.3), 2.0 + 2.0 * np.sin(0.3), 3, 0.4]
    )


@pytest.mark.parametrize("name", ["hold", "line", "circle", "waypoints"])
def test_derivatives_match_central_differences(name):
    # Central difference of derivative k-1 with step h: truncation h²/6 |y^(k+2)| ≈ 2e-9 |y^(k+2)|,
    # rounding ≈ 1e-16 |y^(k-1)| / h. Tolerance: 1e-6 (1 + largest |y^(k)| on the trajectory).
    ref = examples()[name]
    h = 1e-4
    times_s = np.linspace(-1.0, 8.0, 181)
    interior = [t for t in times_s if np.all(np.abs(t - ref.breaks_s) > 2 * h)]
    if ref.kind == REF_CIRCLE:
        interior = [t for t in interior if abs(t - ref.circle[7]) > 2 * h]
    values = np.array([ref.evaluate(t) for t in interior])
    scale = 1.0 + np.abs(values).max(axis=0)
    for n, t in enumerate(interior):
        fd = (ref.evaluate(t + h)[:, :4] - ref.evaluate(t - h)[:, :4]) / (2 * h)
        np.testing.assert_array_less(np.abs(fd - values[n][:, 1:]), 1e-6 * scale[:, 1:])


def test_line_hits_its_endpoints_with_zero_derivatives_and_holds_them():
    ref = examples()["line"]
    begin = np.array([1.0, 2.0, 3.0, 0.3])
    finish = np.array([4.0, -2.0, 5.0, -1.2])
    for t_s, point in [(1.5, begin), (np.nextafter(5.5, 0.0), finish), (5.5, finish)]:
        out = ref.evaluate(t_s)
        np.testing.assert_allclose(out[:, 0], point, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out[:, 1:], 0.0, rtol=0, atol=1e-11)
    for t_s, point in [(-3.0, begin), (1.4, begin), (5.6, finish), (1e6, finish)]:
        out = ref.evaluate(t_s)
        np.testing.assert_allclose(out[:, 0], point, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(out[:, 1:], 0.0)


def test_line_default_end_yaw_keeps_the_start_yaw():
    ref = line([0, 0, 0], [1, 1, 1], start_yaw_rad=0.8, duration_s=2.0)
    for t_s in np.linspace(-1.0, 3.0, 9):
        out = ref.evaluate(t_s)
        assert out[3, 0] == pytest.approx(0.8, abs=1e-15)
        np.testing.assert_array_equal(out[3, 1:], 0.0)


def test_hold_is_constant_everywhere():
    ref = examples()["hold"]
    for t_s in [-1e6, -1.0, 0.0, 0.5, 1.0, 3.0, 1e6]:
        out = ref.evaluate(t_s)
        np.testing.assert_array_equal(out[:, 0], [1.0, -2.0, 3.0, 0.7])
        np.testing.assert_array_equal(out[:, 1:], 0.0)


def _check_waypoint_spec(ref, points, times_s):
    """Pass-through, end-point holds, Catmull-Rom velocity, zero acc..snap, C⁴ at breaks."""
    assert ref.kind == REF_PIECEWISE_POLY
    scale = 1.0 + np.abs(points).max()
    for k, t_k in enumerate(times_s):
        out = ref.evaluate(t_k)
        np.testing.assert_allclose(out[:, 0], points[k], rtol=0, atol=1e-10 * scale)
        if 0 < k < len(times_s) - 1:
            velocity = (points[k + 1] - points[k - 1]) / (times_s[k + 1] - times_s[k - 1])
            np.testing.assert_allclose(out[:, 1], velocity, rtol=0, atol=1e-9 * scale)
        else:
            np.testing.assert_allclose(out[:, 1], 0.0, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(out[:, 2:], 0.0, rtol=0, atol=1e-6 * scale)
        left = ref.evaluate(np.nextafter(t_k, -np.inf))
        if k == 0:  # held before the start
            np.testing.assert_array_equal(left[:, 0], points[0])
            np.testing.assert_array_equal(left[:, 1:], 0.0)
        else:
            np.testing.assert_allclose(left, out, rtol=0, atol=1e-6 * scale)
    after = ref.evaluate(times_s[-1] + 10.0)
    np.testing.assert_allclose(after[:, 0], points[-1], rtol=0, atol=1e-10 * scale)
    np.testing.assert_array_equal(after[:, 1:], 0.0)


def test_waypoints_pass_through_points_and_are_c4():
    _check_waypoint_spec(examples()["waypoints"], WAYPOINTS, WAYPOINT_TIMES_S)


def test_two_waypoints_are_a_smooth_step():
    ref = waypoints([[0, 0, 0, 0], [3, -1, 2, 1]], [1.0, 3.0])
    expected = line([0, 0, 0], [3, -1, 2], end_yaw_rad=1.0, t_start_s=1.0, duration_s=2.0)
    for t_s in np.linspace(0.0, 4.0, 41):
        np.testing.assert_allclose(ref.evaluate(t_s), expected.evaluate(t_s), atol=1e-10)


@settings(max_examples=50, deadline=None)
@given(
    n=st.integers(2, 6),
    seed=st.integers(0, 2**32 - 1),
    t0=st.floats(-10.0, 10.0),
)
def test_random_waypoints_meet_their_spec(n, seed, t0):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-5.0, 5.0, size=(n, 4))
    times_s = t0 + np.cumsum(rng.uniform(0.5, 3.0, size=n))
    _check_waypoint_spec(waypoints(points, times_s), points, times_s)


@pytest.mark.parametrize("name", ["hold", "line", "circle", "waypoints"])
def test_compiled_and_python_kernels_agree(name):
    ref = examples()[name]
    compiled = np.empty((4, 5))
    python = np.empty((4, 5))
    for t_s in np.linspace(-2.0, 9.0, 57):
        evaluate_reference(ref.kind, ref.breaks_s, ref.coeffs, ref.circle, t_s, compiled)
        evaluate_python(ref.kind, ref.breaks_s, ref.coeffs, ref.circle, t_s, python)
        np.testing.assert_allclose(compiled, python, rtol=1e-13, atol=1e-13)


def test_nan_time_gives_nan_and_unknown_kind_raises():
    ref = examples()["line"]
    assert np.all(np.isnan(ref.evaluate(np.nan)))
    out = np.empty((4, 5))
    with pytest.raises(ValueError, match="unknown reference kind"):
        evaluate_reference(7, ref.breaks_s, ref.coeffs, ref.circle, 0.0, out)


def test_layout_of_the_record():
    for ref in examples().values():
        assert ref.breaks_s.dtype == ref.coeffs.dtype == ref.circle.dtype == np.float64
        assert ref.coeffs.shape[1:] == (4, 10)
        assert ref.breaks_s.shape == (ref.coeffs.shape[0] + 1,)
        assert ref.circle.shape == (8,)
        assert ref.evaluate(0.0).shape == (4, 5)
    assert examples()["waypoints"].coeffs.shape == (3, 4, 10)


NAN = float("nan")


@pytest.mark.parametrize(
    ("build", "argument"),
    [
        (lambda: hold([0.0, 0.0], 0.0), "position_m"),
        (lambda: hold([0.0, NAN, 0.0], 0.0), "position_m"),
        (lambda: hold([0.0, 0.0, 0.0], NAN), "yaw_rad"),
        (lambda: line([0, 0], [1, 1, 1], duration_s=1.0), "start_m"),
        (lambda: line([0, 0, 0], [[1, 1, 1]], duration_s=1.0), "end_m"),
        (lambda: line([0, 0, 0], [1, 1, 1], duration_s=0.0), "duration_s"),
        (lambda: line([0, 0, 0], [1, 1, 1], duration_s=-2.0), "duration_s"),
        (lambda: line([0, 0, 0], [1, 1, 1], duration_s=NAN), "duration_s"),
        (lambda: line([0, 0, 0], [1, 1, 1], end_yaw_rad=NAN, duration_s=1.0), "end_yaw_rad"),
        (lambda: line([0, 0, 0], [1, 1, 1], t_start_s=np.inf, duration_s=1.0), "t_start_s"),
        (lambda: circle([0, 0], 1.0, 1.0), "center_m"),
        (lambda: circle([0, 0, 0], 0.0, 1.0), "radius_m"),
        (lambda: circle([0, 0, 0], -1.0, 1.0), "radius_m"),
        (lambda: circle([0, 0, 0], 1.0, 0.0), "period_s"),
        (lambda: circle([0, 0, 0], 1.0, 1.0, phase_rad=NAN), "phase_rad"),
        (lambda: circle([0, 0, 0], 1.0, 1.0, yaw_rad=NAN), "yaw_rad"),
        (lambda: waypoints(np.zeros((3, 3)), [0.0, 1.0, 2.0]), "points"),
        (lambda: waypoints(np.zeros((1, 4)), [0.0]), "points"),
        (lambda: waypoints(np.full((2, 4), NAN), [0.0, 1.0]), "points"),
        (lambda: waypoints(np.zeros((3, 4)), [0.0, 1.0]), "times_s"),
        (lambda: waypoints(np.zeros((3, 4)), [0.0, 1.0, 1.0]), "times_s"),
        (lambda: waypoints(np.zeros((3, 4)), [0.0, 2.0, 1.0]), "times_s"),
        (lambda: waypoints(np.zeros((2, 4)), [0.0, NAN]), "times_s"),
    ],
)
def test_builders_reject_bad_input_naming_the_argument(build, argument):
    with pytest.raises(ValueError, match=rf"^{argument}: "):
        build()
