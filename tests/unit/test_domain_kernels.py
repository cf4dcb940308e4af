"""The world's numeric domain (design §9): within it no obstacle can vanish and every
distance and ray is accurate.

The shape kernels are compared against an independent computation in 60-digit arithmetic
(mpmath) on the very rows the kernels read, at the domain's extremes: coordinates and sizes up
to ``WORLD_LIMIT_M``, sizes down to ``MIN_SIZE_M``, points as far as the divergence radius
allows. Just past the domain the builders refuse the geometry, and a scenario that reaches
past it is one InputError naming the key.
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadfield import InputError
from quadfield.world import kinds as K
from quadfield.world.domain import MAX_DIVERGENCE_M, MIN_SIZE_M, WORLD_LIMIT_M
from quadfield.world.shapes import (
    cast_ray,
    distance_to,
    nearest,
    ray_distance,
    row_for_box,
    row_for_capsule,
    row_for_cylinder,
    row_for_halfspace,
    row_for_sphere,
    world_from_shapes,
)

mp.mp.dps = 60
L = WORLD_LIMIT_M
TOLERANCE_M = 1e-8
"""Accuracy promised within the domain (m); the measured worst case is about 1e-9 m (4 000
random shapes and points up to twice the limit)."""
SETTINGS = settings(max_examples=120, deadline=None)


# --- an independent signed distance in 60 digits, on the row the kernels read -------------


def _v(row: np.ndarray, start: int) -> list:
    return [mp.mpf(float(row[start + i])) for i in range(3)]


def _dot(a: list, b: list) -> mp.mpf:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _sub(a: list, b: list) -> list:
    return [a[i] - b[i] for i in range(3)]


def _norm(a: list) -> mp.mpf:
    return mp.sqrt(_dot(a, a))


def exact_distance(kind: int, row: np.ndarray, p: list) -> mp.mpf:
    """The signed distance (m) from p to the solid of ``row``, in 60-digit arithmetic."""
    if kind == K.SPHERE:
        return _norm(_sub(p, _v(row, K.SPHERE_CENTER))) - mp.mpf(float(row[K.SPHERE_RADIUS]))
    if kind == K.CAPSULE:
        a, b = _v(row, K.CAPSULE_A), _v(row, K.CAPSULE_B)
        u, w = _sub(b, a), _sub(p, a)
        length2 = _dot(u, u)
        t = min(max(_dot(w, u) / length2, 0), 1) if length2 > 0 else mp.mpf(0)
        return _norm([w[i] - t * u[i] for i in range(3)]) - mp.mpf(float(row[K.CAPSULE_RADIUS]))
    if kind == K.HALFSPACE:
        n = _v(row, K.HALFSPACE_NORMAL)
        return _dot(_sub(p, _v(row, K.HALFSPACE_POINT)), n) / _norm(n)
    if kind == K.CYLINDER:
        axis = _v(row, K.CYLINDER_AXIS)
        axis = [c / _norm(axis) for c in axis]
        w = _sub(p, _v(row, K.CYLINDER_CENTER))
        s = _dot(w, axis)
        rho = _norm([w[i] - s * axis[i] for i in range(3)])
        d_radial = rho - mp.mpf(float(row[K.CYLINDER_RADIUS]))
        half = float(row[K.CYLINDER_HALF_LENGTH])
        if math.isinf(half):
            return d_radial
        d_axial = abs(s) - mp.mpf(half)
        if d_radial > 0 or d_axial > 0:
            return mp.sqrt(max(d_radial, 0) ** 2 + max(d_axial, 0) ** 2)
        return max(d_radial, d_axial)
    # a box: q = R^T (p - c) with R the stored rotation
    w = _sub(p, _v(row, K.BOX_CENTER))
    rot = [mp.mpf(float(row[K.BOX_ROTATION + i])) for i in range(9)]
    q = [rot[j] * w[0] + rot[3 + j] * w[1] + rot[6 + j] * w[2] for j in range(3)]
    e = [abs(q[i]) - mp.mpf(float(row[K.BOX_HALF + i])) for i in range(3)]
    if max(e) > 0:
        return mp.sqrt(sum(max(x, 0) ** 2 for x in e))
    return max(e)


def exact_entry(kind: int, row: np.ndarray, o: list, d: list, inside: list) -> mp.mpf:
    """The entry distance (m) of the ray from o (outside) towards the interior point
    ``inside``: the one root of the (convex) signed distance along the segment, by bisection
    in 60 digits."""
    lo, hi = mp.mpf(0), _norm(_sub(inside, o))
    for _ in range(200):
        mid = (lo + hi) / 2
        if exact_distance(kind, row, [o[i] + mid * d[i] for i in range(3)]) > 0:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


# --- shapes at the domain's extremes ---------------------------------------------------------

coordinate = st.one_of(
    st.floats(-L, L, allow_nan=False),
    st.sampled_from([-L, L, 0.0, L - 1.0, -L + 0.5]),
)
size = st.one_of(
    st.floats(MIN_SIZE_M, L, allow_nan=False),
    st.sampled_from([MIN_SIZE_M, L, 1.0]),
    st.floats(-6, 6).map(lambda e: 10.0**e),
)
vec = st.tuples(coordinate, coordinate, coordinate)
unit_parts = st.tuples(*[st.floats(-1.0, 1.0, allow_subnormal=False)] * 3).filter(
    lambda v: math.sqrt(sum(c * c for c in v)) > 0.1
)


@st.composite
def shapes(draw):
    """A shape of any kind as ``(kind, row)``, built through the row builders."""
    kind = draw(st.sampled_from([K.SPHERE, K.CYLINDER, K.BOX, K.HALFSPACE, K.CAPSULE]))
    if kind == K.SPHERE:
        return row_for_sphere(draw(vec), draw(size))
    if kind == K.CYLINDER:
        half = draw(st.one_of(st.just(math.inf), size.map(lambda s: 0.5 * s)))
        return row_for_cylinder(draw(vec), draw(unit_parts), draw(size), half)
    if kind == K.BOX:
        angles = draw(st.tuples(*[st.floats(-math.pi, math.pi)] * 3))
        from quadfield.model.frames import rotation_WB

        half = [0.5 * draw(size) for _ in range(3)]
        return row_for_box(draw(vec), half, np.asarray(rotation_WB(*angles)))
    if kind == K.HALFSPACE:
        return row_for_halfspace(draw(vec), draw(unit_parts))
    return row_for_capsule(draw(vec), draw(vec), draw(size))


far_point = st.tuples(*[st.floats(-2 * L, 2 * L, allow_nan=False)] * 3)


@SETTINGS
@given(shapes(), far_point)
def test_distance_matches_60_digit_arithmetic_at_the_domain_extremes(shape, p):
    kind, row = shape
    kinds, data = world_from_shapes([shape])
    d, nx, ny, nz = distance_to(kinds, data, 0, *p)
    exact = exact_distance(kind, row, [mp.mpf(c) for c in p])
    assert math.isfinite(d)
    assert abs(mp.mpf(d) - exact) <= TOLERANCE_M, (d, float(exact))
    assert abs(math.sqrt(nx * nx + ny * ny + nz * nz) - 1.0) < 1e-12


@SETTINGS
@given(shapes(), far_point, st.floats(0.0, 0.9))
def test_rays_aimed_inside_hit_where_60_digit_arithmetic_does(shape, o, depth):
    """A ray from outside towards a point well inside hits at the exact entry; no obstacle at
    the extremes is missed (vanishes) or hit early."""
    kind, row = shape
    kinds, data = world_from_shapes([shape])
    o_mp = [mp.mpf(c) for c in o]
    d_o = exact_distance(kind, row, o_mp)
    if d_o <= 10 * TOLERANCE_M:
        return  # the origin is inside or on the surface: ray_distance is 0 there
    # a point inside: the centre (or a point behind a half-space's plane), pushed inwards
    if kind == K.HALFSPACE:
        n = _v(row, K.HALFSPACE_NORMAL)
        base = _v(row, K.HALFSPACE_POINT)
        inside = [base[i] - (1 + depth) * n[i] for i in range(3)]
    elif kind == K.CAPSULE:
        a, b = _v(row, K.CAPSULE_A), _v(row, K.CAPSULE_B)
        inside = [a[i] + mp.mpf(depth) * (b[i] - a[i]) for i in range(3)]
    else:
        inside = _v(row, 0)  # sphere, cylinder and box rows start with the centre
    if exact_distance(kind, row, inside) > -10 * TOLERANCE_M:
        return
    direction = _sub(inside, o_mp)
    length = _norm(direction)
    d = [float(c / length) for c in direction]
    scale = math.sqrt(sum(c * c for c in d))
    d = [c / scale for c in d]
    exact = exact_entry(kind, row, o_mp, [mp.mpf(c) for c in d], inside)
    t = ray_distance(kinds, data, 0, *o, *d)
    # the direction was rounded to float: its error moves the entry by up to t * 1e-16 / sin
    allowed = TOLERANCE_M + 1e-12 * float(exact)
    assert math.isfinite(t), "the obstacle vanished for the ray"
    assert abs(mp.mpf(t) - exact) <= allowed, (t, float(exact))
    hit_t, hit_i = cast_ray(kinds, data, *o, *d, math.inf)
    assert hit_i == 0 and hit_t == t


@SETTINGS
@given(st.lists(shapes(), min_size=1, max_size=6), far_point)
def test_nearest_obstacle_never_vanishes(shape_list, p):
    """Over a world of extreme obstacles, ``nearest`` finds the one 60-digit arithmetic finds
    nearest (or one within the tolerance of it) at a finite distance."""
    kinds, data = world_from_shapes(shape_list)
    i, d, _, _, _ = nearest(kinds, data, *p)
    exact = [exact_distance(k, r, [mp.mpf(c) for c in p]) for k, r in shape_list]
    best = min(exact)
    assert 0 <= i < len(shape_list) and math.isfinite(d)
    assert abs(mp.mpf(d) - best) <= TOLERANCE_M
    assert abs(exact[i] - best) <= 2 * TOLERANCE_M


def test_far_past_the_domain_the_kernels_overflow_which_is_why_it_is_bounded():
    """The measurement behind the bound: at 1e155 m a capsule's distance is no longer finite
    (and the obstacle would vanish) -- rows like it cannot be built."""
    row = np.zeros(K.ROW)
    row[K.CAPSULE_A : K.CAPSULE_A + 3] = (-1e155, 3.5, 7.0)
    row[K.CAPSULE_B : K.CAPSULE_B + 3] = (1e155, 3.5, 7.0)
    row[K.CAPSULE_RADIUS] = 1.0
    kinds = np.array([K.CAPSULE])
    with np.errstate(all="ignore"):
        d = distance_to(kinds, row[None, :], 0, 0.0, 3.5, 7.0)[0]
    assert not math.isfinite(d) or d > 1.0  # wrong: the point is on the axis (d = -1)
    with pytest.raises(ValueError, match="world's limit"):
        row_for_capsule((-1e155, 3.5, 7.0), (1e155, 3.5, 7.0), 1.0)


@pytest.mark.parametrize(
    "build",
    [
        lambda x: row_for_sphere((x, 0.0, 0.0), 1.0),
        lambda x: row_for_sphere((0.0, 0.0, 0.0), x),
        lambda x: row_for_capsule((0.0, 0.0, 0.0), (0.0, x, 0.0), 1.0),
        lambda x: row_for_box((0.0, 0.0, x), (1.0, 1.0, 1.0)),
        lambda x: row_for_cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), x),
        lambda x: row_for_halfspace((0.0, 0.0, -x), (0.0, 0.0, 1.0)),
    ],
)
@given(st.floats(1.0000001 * L, 1e308))
@settings(max_examples=20, deadline=None)
def test_builders_refuse_geometry_past_the_limit(build, x):
    with pytest.raises(ValueError, match="world's limit"):
        build(x)
    build(L)  # the limit itself is inside


@given(st.floats(0.0, 0.999 * MIN_SIZE_M, exclude_min=True))
@settings(max_examples=20, deadline=None)
def test_builders_refuse_sizes_below_the_smallest(x):
    for build in (
        lambda: row_for_sphere((0.0, 0.0, 0.0), x),
        lambda: row_for_capsule((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), x),
        lambda: row_for_box((0.0, 0.0, 0.0), (0.5 * x, 1.0, 1.0)),
        lambda: row_for_cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), x),
    ):
        with pytest.raises(ValueError, match=r"at least|positive"):
            build()


# --- through the scenario: start beside a huge obstacle, geometry past the limit ----------


def _scenario(obstacles, start, goal, **extra):
    base = {
        "name": "domain",
        "duration_s": 1.0,
        "start": {"position_m": list(start)},
        "goal": {"position_m": list(goal)},
        "obstacles": obstacles,
        **extra,
    }
    from quadfield.scenario.loader import scenario_from_dict

    return scenario_from_dict(base, "scenario 'domain'")


@given(
    st.floats(-math.pi, math.pi),
    st.floats(-1.2, 1.2),
    st.floats(0.5 * L, L),
    st.floats(0.6, 1e3),
)
@settings(max_examples=60, deadline=None)
def test_a_start_just_outside_a_huge_sphere_is_accepted(azimuth, elevation, radius, gap):
    """A sphere of radius up to the limit whose surface lies ``gap`` m (10 m in the report's
    case) from the start: accepted, at the distance 60-digit arithmetic gives, never refused
    as "inside" by rounding. The bounding sphere (0.5 m) decides only below 0.5 m."""
    direction = [
        math.cos(elevation) * math.cos(azimuth),
        math.cos(elevation) * math.sin(azimuth),
        math.sin(elevation),
    ]
    start = (0.0, 0.0, 7.0)
    centre = [start[i] - (radius + gap) * direction[i] for i in range(3)]
    if max(abs(c) for c in centre) > L:
        centre = [c * L / max(abs(c) for c in centre) for c in centre]
    sphere = {"type": "sphere", "center_m": centre, "radius_m": radius}
    exact = float(exact_distance(K.SPHERE, row_for_sphere(centre, radius)[1], list(start)))
    if exact <= 0.5 + 1e-6:
        return
    sc = _scenario(
        [sphere], start, (start[0] + direction[0], start[1] + direction[1], 7.0 + direction[2])
    )
    kinds, data = world_from_shapes([row_for_sphere(centre, radius)])
    assert abs(distance_to(kinds, data, 0, *start)[0] - exact) <= TOLERANCE_M
    assert sc.obstacles[0].radius_m == radius


def test_the_reports_case_a_sphere_ten_metres_below_the_start():
    sphere = {"type": "sphere", "center_m": [0.0, 0.0, -L], "radius_m": L}
    sc = _scenario([sphere], (0.0, 0.0, 10.0), (5.0, 0.0, 10.0))
    kinds, data = world_from_shapes([row_for_sphere((0.0, 0.0, -L), L)])
    assert abs(distance_to(kinds, data, 0, 0.0, 0.0, 10.0)[0] - 10.0) <= 1e-9
    assert sc.start.position_m == (0.0, 0.0, 10.0)
    with pytest.raises(InputError, match="inside"):
        _scenario([sphere], (0.0, 0.0, -0.001), (5.0, 0.0, 10.0))


@pytest.mark.parametrize(
    ("obstacle", "key"),
    [
        (
            {"type": "capsule", "a_m": [-1e154, 3.5, 7], "b_m": [1e154, 3.5, 7], "radius_m": 1},
            "obstacles.0.a_m.0",
        ),
        ({"type": "sphere", "center_m": [5, 0, 7], "radius_m": 1e155}, "obstacles.0.radius_m"),
        ({"type": "box", "center_m": [5, 0, 7], "size_m": [1e155, 1, 1]}, "obstacles.0.size_m.0"),
        ({"type": "cylinder", "center_m": [5, 0], "radius_m": 1e155}, "obstacles.0.radius_m"),
        (
            {"type": "cylinder", "center_m": [5, 0, 7], "radius_m": 1, "length_m": 1e-9},
            "obstacles.0.length_m",
        ),
        (
            {"type": "halfspace", "point_m": [0, 0, -1e7], "normal": [0, 0, 1]},
            "obstacles.0.point_m.2",
        ),
        (
            {"type": "halfspace", "point_m": [0, 0, -1], "normal": [0, 0, 1e-9]},
            "obstacles.0.normal",
        ),
        (
            {"type": "cylinder", "center_m": [5, 0], "radius_m": 1, "axis": [1e9, 0, 0]},
            "obstacles.0.axis.0",
        ),
        (
            {"type": "cylinder", "center_m": [5, 0], "radius_m": 1, "axis": [0, 5e-324, 0]},
            "obstacles.0.axis",
        ),
    ],
)
def test_geometry_past_the_domain_is_refused_naming_the_key(obstacle, key):
    with pytest.raises(InputError) as info:
        _scenario([obstacle], (0.0, 0.0, 7.0), (10.0, 0.0, 7.0))
    assert info.value.key == key, info.value.message
    assert "\n" not in info.value.message and "{" not in info.value.message


@given(st.floats(1e4, 1e7), st.sampled_from(["start", "goal"]))
@settings(max_examples=30, deadline=None)
def test_start_and_goal_must_lie_within_the_divergence_radius(far, which):
    """The run's divergence guard measures |position|; a start or goal beyond it is refused."""
    limit = 1e4
    points = {"start": (0.0, 0.0, 7.0), "goal": (10.0, 0.0, 7.0)}
    x = min(far, L)
    points[which] = (x, 0.0, 7.0)
    inside = math.hypot(*points[which]) < limit
    try:
        _scenario([], points["start"], points["goal"], limits={"divergence_m": limit})
        assert inside
    except InputError as exc:
        assert not inside
        assert exc.key == f"{which}.position_m"
        assert "divergence_m" in exc.problem
    # with a divergence radius that covers it, the same point is accepted
    _scenario([], points["start"], points["goal"], limits={"divergence_m": MAX_DIVERGENCE_M})
