"""The body-mounted laser scanner (sensors.laser): ray pattern, one scan, the nearest return.

Ray patterns are checked against their definition (count, unit length, spacing, fields of
view); scans against worlds whose ranges are known in closed form (a sphere or a wall ahead
and behind, the vehicle turned by a rotation built here from elementary rotations, not from
quadfield.model.frames); the noise and the dropouts against their distributions over many
rays (within 4 standard errors); the nearest return against a plain minimum over the rays; the
scan split into its geometry (``cast_rays``) and its measurement (``measure``) against the
one-loop definition of a scan, bit for bit, draws included.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadfield.model.frames import attitude_trig, rotation_from_trig
from quadfield.navigation.potential import FieldGains, khatib_magnitude
from quadfield.sensors.laser import (
    BELOW_MIN_CONTACT,
    BELOW_MIN_IGNORE,
    LaserParams,
    cast_rays,
    measure,
    nearest_return,
    ray_cutoff,
    ray_directions_B,
    scan,
)
from quadfield.world.shapes import (
    cast_ray,
    row_for_cylinder,
    row_for_halfspace,
    row_for_sphere,
    world_from_shapes,
)

TWO_PI = 2.0 * math.pi
SETTINGS = settings(max_examples=60, deadline=None)
ANGLE = st.floats(-1.3, 1.3, allow_nan=False)
YAW = st.floats(-math.pi, math.pi, allow_nan=False)


def params(**kw) -> LaserParams:
    base = dict(
        min_range_m=0.1,
        max_range_m=10.0,
        noise_std_m=0.0,
        dropout_probability=0.0,
        below_min=BELOW_MIN_IGNORE,
        scan_every=1,
        keep_every=1,
        dt_s=1e-3,
        seed=0,
    )
    base.update(kw)
    return LaserParams(**base)


def rot(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_WB = Rz(psi) Ry(theta) Rx(phi), from the elementary rotations."""
    c, s = math.cos, math.sin
    Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def do_scan(p, att, dirs, world, lp, rng=None) -> np.ndarray:
    """One scan; noise and dropouts from ``rng`` (a fresh generator seeded 0 when None)."""
    kinds, data = world
    rng = np.random.default_rng(0) if rng is None else rng
    ranges = np.full(dirs.shape[0], -1.0)
    scan(
        float(p[0]),
        float(p[1]),
        float(p[2]),
        attitude_trig(*map(float, att)),
        np.ascontiguousarray(dirs, dtype=np.float64),
        kinds,
        data,
        lp,
        rng,
        ranges,
    )
    return ranges


def sphere_range(o, d, c, r) -> float:
    """First meeting of the ray o + t d (unit d) with a sphere, from the quadratic."""
    w = np.asarray(c, float) - np.asarray(o, float)
    b = float(d @ w)
    disc = b * b - (float(w @ w) - r * r)
    if disc < 0.0:
        return math.inf
    t = b - math.sqrt(disc)
    return t if t >= 0.0 else math.inf


def azimuths(dirs: np.ndarray) -> np.ndarray:
    return np.arctan2(dirs[:, 1], dirs[:, 0])


def elevations(dirs: np.ndarray) -> np.ndarray:
    return np.arcsin(np.clip(dirs[:, 2], -1.0, 1.0))


# ---------------------------------------------------------------------------------------------
# ray pattern


@pytest.mark.parametrize(
    "h, v, hfov, vfov",
    [
        (360, 1, TWO_PI, 0.0),
        (720, 1, TWO_PI, 0.0),
        (45, 90, TWO_PI, math.pi),
        (7, 5, 1.2, 0.8),
        (1, 1, 1.0, 0.0),
        (13, 4, TWO_PI, 0.5),
    ],
)
def test_ray_count_and_unit_length(h, v, hfov, vfov):
    dirs = ray_directions_B(h, v, hfov, vfov)
    assert dirs.shape == (h * v, 3)
    assert dirs.dtype == np.float64 and dirs.flags["C_CONTIGUOUS"]
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, rtol=0, atol=1e-15)


@pytest.mark.parametrize("n", [3, 4, 5, 45, 360, 720])
def test_full_ring_is_evenly_spaced_without_a_repeated_end(n):
    dirs = ray_directions_B(n, 1, TWO_PI, 0.0)
    np.testing.assert_array_equal(dirs[:, 2], 0.0)
    az = np.sort(azimuths(dirs))
    gaps = np.diff(np.concatenate([az, [az[0] + TWO_PI]]))  # the wrap-around gap included
    np.testing.assert_allclose(gaps, TWO_PI / n, rtol=0, atol=1e-12)
    # no two rays coincide (a ring that also sampled +pi would repeat -pi)
    chord = np.linalg.norm(dirs[:, None, :] - dirs[None, :, :], axis=-1)
    chord[np.arange(n), np.arange(n)] = np.inf
    assert chord.min() == pytest.approx(2 * math.sin(math.pi / n), rel=1e-9)


def test_even_ring_contains_body_forward_and_backward():
    dirs = ray_directions_B(8, 1, TWO_PI, 0.0)
    for target in ([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]):
        assert np.min(np.linalg.norm(dirs - target, axis=1)) < 1e-15


@pytest.mark.parametrize("n, fov", [(7, 1.2), (2, 0.5), (91, math.pi), (10, 6.0)])
def test_partial_ring_spans_its_field_of_view_centred_on_body_x(n, fov):
    dirs = ray_directions_B(n, 1, fov, 0.0)
    np.testing.assert_array_equal(dirs[:, 2], 0.0)
    az = azimuths(dirs)
    np.testing.assert_allclose(az, np.linspace(-fov / 2, fov / 2, n), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.diff(az), fov / (n - 1), rtol=0, atol=1e-12)
    assert az.mean() == pytest.approx(0.0, abs=1e-12)


def test_single_ray_points_along_body_x():
    np.testing.assert_array_equal(ray_directions_B(1, 1, 0.3, 0.0), [[1.0, 0.0, 0.0]])


def test_block_rows_span_the_vertical_field_of_view_centred_on_the_body_plane():
    h, v, hfov, vfov = 9, 5, 1.0, 0.8
    dirs = ray_directions_B(h, v, hfov, vfov)
    el = elevations(dirs).reshape(v, h)
    expected = np.linspace(-vfov / 2, vfov / 2, v)
    # row-major, vertical index outer: each row of h rays shares one elevation
    np.testing.assert_allclose(el, np.repeat(expected[:, None], h, axis=1), rtol=0, atol=1e-12)
    assert el.mean() == pytest.approx(0.0, abs=1e-12)
    az = azimuths(dirs).reshape(v, h)
    np.testing.assert_allclose(
        az, np.repeat(np.linspace(-hfov / 2, hfov / 2, h)[None, :], v, axis=0), atol=1e-12
    )
    # mirror symmetric about the body xy plane
    mirrored = dirs * [1.0, 1.0, -1.0]
    np.testing.assert_allclose(mirrored.reshape(v, h, 3)[::-1].reshape(-1, 3), dirs, atol=1e-15)


def test_authors_block_covers_the_whole_sphere():
    dirs = ray_directions_B(45, 90, TWO_PI, math.pi)
    el = elevations(dirs).reshape(90, 45)
    np.testing.assert_allclose(el[:, 0], np.linspace(-math.pi / 2, math.pi / 2, 90), atol=1e-7)
    assert dirs[:, 2].min() == pytest.approx(-1.0, abs=1e-15)
    assert dirs[:, 2].max() == pytest.approx(1.0, abs=1e-15)
    # away from the poles each row is a full ring of 45 evenly spaced azimuths
    row = np.sort(azimuths(dirs.reshape(90, 45, 3)[45]))
    gaps = np.diff(np.concatenate([row, [row[0] + TWO_PI]]))
    np.testing.assert_allclose(gaps, TWO_PI / 45, atol=1e-12)


def test_a_single_block_row_lies_in_the_body_plane():
    dirs = ray_directions_B(12, 1, TWO_PI, 0.7)
    np.testing.assert_array_equal(dirs[:, 2], 0.0)


@pytest.mark.parametrize("h, v", [(0, 1), (1, 0), (-3, 2)])
def test_a_scan_needs_a_ray(h, v):
    with pytest.raises(ValueError, match="at least one ray"):
        ray_directions_B(h, v, TWO_PI, 0.0)


# ---------------------------------------------------------------------------------------------
# one scan against worlds with known ranges

AXES_B = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [0, 0, 1.0], [0, 0, -1.0]])


def test_spheres_straight_ahead_and_behind():
    p = np.array([1.0, 2.0, 3.0])
    world = world_from_shapes(
        [
            row_for_sphere(p + np.array([5.0, 0, 0]), 1.0),
            row_for_sphere(p - np.array([3.0, 0, 0]), 0.5),
        ]
    )
    ranges = do_scan(p, (0.0, 0.0, 0.0), AXES_B, world, params())
    np.testing.assert_allclose(ranges[:2], [4.0, 2.5], rtol=0, atol=1e-12)
    assert np.all(np.isinf(ranges[2:]))


def test_walls_ahead_and_behind_for_a_yawed_vehicle():
    """Yawed by +90 deg, body +x looks along world +y and body -x along world -y."""
    world = world_from_shapes(
        [row_for_halfspace([0, 3.0, 0], [0, -1.0, 0]), row_for_halfspace([0, -2.0, 0], [0, 1, 0])]
    )
    ranges = do_scan((0, 0, 0), (0.0, 0.0, math.pi / 2), AXES_B, world, params())
    np.testing.assert_allclose(ranges[:4], [3.0, 2.0, math.inf, math.inf], atol=1e-12)


@SETTINGS
@given(phi=ANGLE, theta=ANGLE, psi=YAW, d=st.floats(0.5, 8.0))
def test_body_x_range_to_a_wall_follows_the_attitude(phi, theta, psi, d):
    """Wall x = d (solid beyond): body +x points along R e_x, so the range is d / (R e_x)_x."""
    world = world_from_shapes([row_for_halfspace([d, 0.0, 0.0], [-1.0, 0.0, 0.0])])
    ranges = do_scan((0, 0, 0), (phi, theta, psi), AXES_B[:2], world, params(max_range_m=1e6))
    R = rot(phi, theta, psi)
    for k, sign in ((0, 1.0), (1, -1.0)):
        along = sign * R[0, 0]  # x component of the world direction of body +-x
        expected = d / along if along > 1e-9 else math.inf
        if math.isfinite(expected) and expected <= 1e6:
            assert ranges[k] == pytest.approx(expected, rel=1e-12)
        else:
            assert math.isinf(ranges[k])


@SETTINGS
@given(phi=ANGLE, theta=ANGLE, psi=YAW)
def test_body_x_range_to_a_sphere_follows_the_attitude(phi, theta, psi):
    """A sphere placed 4 m along the rotated body +x (and one along -x): the ranges are the
    analytic distances to their surfaces along the rotated directions."""
    R = rot(phi, theta, psi)
    p = np.array([0.3, -0.2, 5.0])
    ex = R[:, 0]
    off = R[:, 1] * 0.4  # off the ray's line: the ray meets the sphere off-centre
    world = world_from_shapes(
        [row_for_sphere(p + 4.0 * ex + off, 1.0), row_for_sphere(p - 2.5 * ex, 0.7)]
    )
    ranges = do_scan(p, (phi, theta, psi), AXES_B[:2], world, params())
    assert ranges[0] == pytest.approx(sphere_range(p, ex, p + 4.0 * ex + off, 1.0), rel=1e-12)
    assert ranges[1] == pytest.approx(2.5 - 0.7, rel=1e-12)


def test_every_ray_of_a_turned_block_sees_the_analytic_sphere_range():
    rng = np.random.default_rng(4)
    dirs = ray_directions_B(90, 7, TWO_PI, 1.5)
    p = np.array([1.0, 1.0, 1.0])
    centre, radius = np.array([2.5, 1.8, 1.6]), 1.0
    world = world_from_shapes([row_for_sphere(centre, radius)])
    for _ in range(5):
        att = rng.uniform([-0.8, -0.8, -math.pi], [0.8, 0.8, math.pi])
        ranges = do_scan(p, att, dirs, world, params())
        dirs_W = dirs @ rot(*att).T
        expected = np.array([sphere_range(p, d, centre, radius) for d in dirs_W])
        assert np.isfinite(expected).sum() > 20
        np.testing.assert_array_equal(np.isinf(ranges), np.isinf(expected))
        fin = np.isfinite(expected)
        np.testing.assert_allclose(ranges[fin], expected[fin], rtol=1e-12)


def test_the_first_surface_hides_the_ones_behind():
    world = world_from_shapes([row_for_sphere([6.0, 0, 0], 1.0), row_for_sphere([3.0, 0, 0], 0.5)])
    ranges = do_scan((0, 0, 0), (0, 0, 0), AXES_B[:1], world, params())
    assert ranges[0] == pytest.approx(2.5, abs=1e-12)


def test_max_range_cut():
    world = world_from_shapes([row_for_sphere([5.0, 0, 0], 1.0)])  # surface 4 m ahead
    assert math.isinf(
        do_scan((0, 0, 0), (0, 0, 0), AXES_B[:1], world, params(max_range_m=3.999))[0]
    )
    assert do_scan((0, 0, 0), (0, 0, 0), AXES_B[:1], world, params(max_range_m=4.001))[0] == (
        pytest.approx(4.0, abs=1e-12)
    )
    assert do_scan((0, 0, 0), (0, 0, 0), AXES_B[:1], world, params(max_range_m=4.0))[0] == (
        pytest.approx(4.0, abs=1e-12)
    )


def test_the_scan_reports_returns_below_the_minimum_range():
    """The scan is the raw measurement; the minimum range is applied by the estimate."""
    world = world_from_shapes([row_for_halfspace([0.05, 0, 0], [-1.0, 0, 0])])
    r = do_scan((0, 0, 0), (0, 0, 0), AXES_B[:1], world, params(min_range_m=1.0))
    assert r[0] == pytest.approx(0.05, abs=1e-15)


def test_inside_an_obstacle_every_ray_returns_zero():
    world = world_from_shapes([row_for_cylinder([0, 0, 0], [0, 0, 1], 2.0)])
    ranges = do_scan((0.5, 0.3, 7.0), (0.2, -0.1, 1.0), AXES_B, world, params())
    np.testing.assert_array_equal(ranges, 0.0)


# ---------------------------------------------------------------------------------------------
# noise and dropouts: distributions over many rays

N_RAYS = 20_000
SAME_RAY = np.tile([1.0, 0.0, 0.0], (N_RAYS, 1))
WALL_3M = world_from_shapes([row_for_halfspace([3.0, 0, 0], [-1.0, 0, 0])])


def test_range_noise_is_gaussian_with_the_set_deviation():
    sigma = 0.01
    rng = np.random.default_rng(11)
    r = do_scan((0, 0, 0), (0, 0, 0), SAME_RAY, WALL_3M, params(noise_std_m=sigma), rng)
    assert np.all(np.isfinite(r))
    n = r.size
    assert abs(r.mean() - 3.0) < 4 * sigma / math.sqrt(n)
    assert abs(r.std(ddof=1) - sigma) < 4 * sigma / math.sqrt(2 * (n - 1))
    # the shape too: the share within one deviation is 68.27 %
    p1 = math.erf(1 / math.sqrt(2))
    share = np.mean(np.abs(r - 3.0) < sigma)
    assert abs(share - p1) < 4 * math.sqrt(p1 * (1 - p1) / n)
    assert len(np.unique(r)) > 0.99 * n  # independent draws, not one offset for all rays


@pytest.mark.parametrize("excess_sigmas", [0.0, 1.0, -1.0, 3.0])
def test_no_return_beyond_max_range_is_judged_on_the_measured_range(excess_sigmas):
    """A surface at max_range + k sigma returns only when the noise brings the measured range
    to max_range or below: a share Phi(-k) of the rays."""
    sigma, max_range = 0.02, 5.0
    d = max_range + excess_sigmas * sigma
    world = world_from_shapes([row_for_halfspace([d, 0, 0], [-1.0, 0, 0])])
    rng = np.random.default_rng(3)
    r = do_scan(
        (0, 0, 0), (0, 0, 0), SAME_RAY, world, params(noise_std_m=sigma, max_range_m=max_range), rng
    )
    p = 0.5 * (1 + math.erf(-excess_sigmas / math.sqrt(2)))
    share = np.mean(np.isfinite(r))
    assert abs(share - p) < 4 * math.sqrt(p * (1 - p) / N_RAYS) + 1e-12
    assert np.all(r[np.isfinite(r)] <= max_range)


def test_noisy_ranges_never_go_negative():
    world = world_from_shapes([row_for_halfspace([0.002, 0, 0], [-1.0, 0, 0])])
    rng = np.random.default_rng(5)
    r = do_scan((0, 0, 0), (0, 0, 0), SAME_RAY, world, params(noise_std_m=0.01), rng)
    assert r.min() == 0.0
    # P(0.002 + N(0, 0.01) < 0) = Phi(-0.2)
    p = 0.5 * (1 + math.erf(-0.2 / math.sqrt(2)))
    assert abs(np.mean(r == 0.0) - p) < 4 * math.sqrt(p * (1 - p) / N_RAYS)


@pytest.mark.parametrize("p", [0.05, 0.25, 0.6])
def test_dropout_fraction(p):
    rng = np.random.default_rng(17)
    r = do_scan((0, 0, 0), (0, 0, 0), SAME_RAY, WALL_3M, params(dropout_probability=p), rng)
    share = np.mean(np.isinf(r))
    assert abs(share - p) < 4 * math.sqrt(p * (1 - p) / N_RAYS)
    np.testing.assert_array_equal(r[np.isfinite(r)], 3.0)  # no noise: the others are exact


def test_dropouts_and_noise_together():
    sigma, p = 0.005, 0.3
    rng = np.random.default_rng(23)
    r = do_scan(
        (0, 0, 0),
        (0, 0, 0),
        SAME_RAY,
        WALL_3M,
        params(noise_std_m=sigma, dropout_probability=p),
        rng,
    )
    fin = r[np.isfinite(r)]
    assert abs(1 - fin.size / N_RAYS - p) < 4 * math.sqrt(p * (1 - p) / N_RAYS)
    assert abs(fin.mean() - 3.0) < 4 * sigma / math.sqrt(fin.size)
    assert abs(fin.std(ddof=1) - sigma) < 4 * sigma / math.sqrt(2 * (fin.size - 1))


def test_no_noise_and_no_dropout_by_default():
    r = do_scan((0, 0, 0), (0, 0, 0), SAME_RAY[:1000], WALL_3M, params())
    np.testing.assert_array_equal(r, 3.0)


def test_seeding_reproduces_a_noisy_scan_exactly_and_seeds_differ():
    lp = params(noise_std_m=0.01, dropout_probability=0.2)
    dirs = SAME_RAY[:2000]

    def seeded(seed):
        return do_scan((0, 0, 0), (0, 0, 0), dirs, WALL_3M, lp, np.random.default_rng(seed))

    a, b = seeded(42), seeded(42)
    np.testing.assert_array_equal(a, b)
    c = seeded(43)
    assert not np.array_equal(np.isinf(a), np.isinf(c))
    both = np.isfinite(a) & np.isfinite(c)
    assert np.all(a[both] != c[both])
    # one generator moves on: its next scan is a different draw
    rng = np.random.default_rng(42)
    first = do_scan((0, 0, 0), (0, 0, 0), dirs, WALL_3M, lp, rng)
    np.testing.assert_array_equal(first, a)
    assert not np.array_equal(do_scan((0, 0, 0), (0, 0, 0), dirs, WALL_3M, lp, rng), a)
    # and numpy's global stream plays no part
    np.random.seed(1)
    np.testing.assert_array_equal(seeded(42), a)


# ---------------------------------------------------------------------------------------------
# the estimate from one scan


def estimate(ranges, dirs, att, lp):
    return nearest_return(
        np.asarray(ranges, dtype=np.float64),
        np.ascontiguousarray(dirs, dtype=np.float64),
        attitude_trig(*map(float, att)),
        lp,
    )


def unit_rows(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@SETTINGS
@given(
    phi=ANGLE,
    theta=ANGLE,
    psi=YAW,
    values=st.lists(st.one_of(st.floats(0.0, 20.0), st.just(math.inf)), min_size=1, max_size=40),
    contact=st.booleans(),
    seed=st.integers(0, 1000),
)
def test_nearest_return_against_a_plain_minimum(phi, theta, psi, values, contact, seed):
    lp = params(min_range_m=0.5, below_min=BELOW_MIN_CONTACT if contact else BELOW_MIN_IGNORE)
    ranges = np.array(values)
    dirs = unit_rows(np.random.default_rng(seed), ranges.size)
    rho, gx, gy, gz = estimate(ranges, dirs, (phi, theta, psi), lp)
    finite = np.isfinite(ranges)
    below = finite & (ranges < 0.5)
    valid = finite & (ranges >= 0.5)
    if contact and below.any():
        assert rho == 0.0
        j = int(np.argmin(np.where(below, ranges, np.inf)))
    elif valid.any():
        assert rho == ranges[valid].min()
        j = int(np.argmin(np.where(valid, ranges, np.inf)))
    else:
        assert math.isinf(rho) and (gx, gy, gz) == (0.0, 0.0, 0.0)
        return
    np.testing.assert_allclose([gx, gy, gz], -rot(phi, theta, psi) @ dirs[j], atol=1e-12)
    assert math.hypot(gx, gy, gz) == pytest.approx(1.0, abs=1e-12)


def test_nearest_return_picks_the_minimum_and_points_back_from_it():
    att = (0.3, -0.2, 2.0)
    dirs = ray_directions_B(8, 1, TWO_PI, 0.0)
    ranges = np.array([5.0, 3.0, np.inf, 1.7, 2.2, np.inf, 9.0, 1.71])
    rho, *g = estimate(ranges, dirs, att, params())
    assert rho == 1.7
    np.testing.assert_allclose(g, -rot(*att) @ dirs[3], atol=1e-15)


def test_returns_below_the_minimum_range_are_ignored():
    dirs = AXES_B[:4]
    ranges = [0.05, 2.0, np.inf, 3.0]
    rho, *g = estimate(ranges, dirs, (0, 0, 0), params(min_range_m=0.1))
    assert rho == 2.0
    np.testing.assert_allclose(g, [1.0, 0.0, 0.0], atol=1e-15)  # -(body -x) at zero attitude


def test_returns_below_the_minimum_range_as_contact():
    dirs = AXES_B[:4]
    ranges = [0.05, 2.0, np.inf, 3.0]
    rho, *g = estimate(
        ranges, dirs, (0, 0, 0.5), params(min_range_m=0.1, below_min=BELOW_MIN_CONTACT)
    )
    assert rho == 0.0
    np.testing.assert_allclose(g, -rot(0, 0, 0.5) @ dirs[0], atol=1e-15)
    # with nothing below the minimum, contact mode is the plain nearest return
    rho, *_ = estimate([2.0, 3.0], dirs[:2], (0, 0, 0), params(below_min=BELOW_MIN_CONTACT))
    assert rho == 2.0


def test_a_return_at_exactly_the_minimum_range_is_valid():
    rho, *_ = estimate([1.0, 2.0], AXES_B[:2], (0, 0, 0), params(min_range_m=1.0))
    assert rho == 1.0


@pytest.mark.parametrize(
    "ranges, lp",
    [
        ([np.inf] * 5, params()),
        ([0.01, 0.02, np.inf, 0.05, np.inf], params(min_range_m=0.1)),
    ],
)
def test_no_valid_return_means_no_repulsion(ranges, lp):
    rho, gx, gy, gz = estimate(ranges, AXES_B[:5], (0.1, 0.2, 0.3), lp)
    assert math.isinf(rho) and rho > 0
    assert (gx, gy, gz) == (0.0, 0.0, 0.0)
    gains = FieldGains(
        k_a=3.0,
        k_r=5.0,
        k_y=3.0,
        k_vel=40.0,
        k_acc=20.0,
        k_jerk=10.0,
        k_psi=8.0,
        rho_max_m=3.0,
        radius_m=0.5,
        rho_floor_m=1e-3,
        sum_obstacles=False,
    )
    assert khatib_magnitude(rho - gains.radius_m, gains) == 0.0


def test_ring_estimate_of_a_wall_is_within_the_discretisation_bound():
    """A ring of N rays and a wall at distance d in an arbitrary horizontal direction: the
    nearest ray is at most pi/N off the wall normal, so d <= rho_real <= d / cos(pi/N), and
    the estimated gradient is within pi/N of the wall normal."""
    rng = np.random.default_rng(8)
    for n in (12, 90, 360):
        dirs = ray_directions_B(n, 1, TWO_PI, 0.0)
        for _ in range(10):
            az, d, psi = rng.uniform(-math.pi, math.pi), rng.uniform(0.5, 4.0), rng.uniform(-3, 3)
            normal = np.array([math.cos(az), math.sin(az), 0.0])  # from the wall to the vehicle
            world = world_from_shapes([row_for_halfspace(-d * normal, normal)])
            ranges = do_scan((0, 0, 0), (0, 0, psi), dirs, world, params())
            rho, *g = estimate(ranges, dirs, (0, 0, psi), params())
            assert d - 1e-12 <= rho <= d / math.cos(math.pi / n) + 1e-12
            angle = math.acos(min(1.0, float(np.dot(g, normal))))
            assert angle <= math.pi / n + 1e-9


# ---------------------------------------------------------------------------------------------
# the scan as geometry then measurement


def interleaved_scan(p, tr, dirs, world, lp, rng) -> np.ndarray:
    """The scan as one loop over the rays, each cast and then measured before the next (the
    scanner's definition, design §10.2): per ray a uniform draw for the dropout when
    p > 0, then a normal draw for the noise when the ray returned and sigma > 0."""
    kinds, data = world
    R = rotation_from_trig(tr)
    out = np.empty(dirs.shape[0])
    for j, (bx, by, bz) in enumerate(dirs):
        dx = R[0] * bx + R[1] * by + R[2] * bz
        dy = R[3] * bx + R[4] * by + R[5] * bz
        dz = R[6] * bx + R[7] * by + R[8] * bz
        t = cast_ray(kinds, data, *p, dx, dy, dz, lp.max_range_m + 6.0 * lp.noise_std_m)[0]
        if lp.dropout_probability > 0.0 and rng.random() < lp.dropout_probability:
            t = math.inf
        if math.isfinite(t) and lp.noise_std_m > 0.0:
            t = max(t + lp.noise_std_m * rng.standard_normal(), 0.0)
        out[j] = math.inf if t > lp.max_range_m else t
    return out


def random_world(rng: np.random.Generator):
    shapes = [row_for_sphere(rng.uniform(-4, 4, 3), rng.uniform(0.3, 2.0)) for _ in range(3)]
    shapes.append(row_for_cylinder(rng.uniform(-4, 4, 3), rng.normal(size=3), 0.5))
    shapes.append(row_for_halfspace((0, 0, rng.uniform(-6, -2)), (0, 0.1, 1)))
    return world_from_shapes(shapes)


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    noise=st.sampled_from([0.0, 0.01, 0.3]),
    dropout=st.sampled_from([0.0, 0.05, 0.5]),
    max_range=st.floats(0.5, 12.0),
)
def test_scan_is_cast_rays_then_measure_with_the_draws_of_the_one_loop_scan(
    seed, noise, dropout, max_range
):
    """``scan`` (and ``cast_rays`` then ``measure``) equals the one-loop scan bit for bit, with
    the generator left in the same state: the same draws in the same order."""
    rng = np.random.default_rng(seed)
    world = random_world(rng)
    dirs = ray_directions_B(int(rng.integers(1, 40)), int(rng.integers(1, 8)), TWO_PI, 2.0)
    lp = params(noise_std_m=noise, dropout_probability=dropout, max_range_m=max_range)
    p = tuple(float(v) for v in rng.uniform(-3, 3, 3))
    tr = attitude_trig(*map(float, rng.uniform(-1.3, 1.3, 3)))
    g1, g2, g3 = (np.random.default_rng(seed + 1) for _ in range(3))
    expected = interleaved_scan(p, tr, dirs, world, lp, g1)
    got = np.empty(len(dirs))
    scan(*p, tr, dirs, *world, lp, g2, got)
    assert np.array_equal(got, expected)
    true = np.empty(len(dirs))
    cast_rays(*p, tr, dirs, *world, ray_cutoff(lp), true)
    split = np.empty(len(dirs))
    measure(true, lp, g3, split)
    assert np.array_equal(split, expected)
    assert g1.random() == g2.random() == g3.random()


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    noise=st.sampled_from([0.0, 0.02]),
    dropout=st.sampled_from([0.0, 0.2]),
)
def test_measure_follows_its_definition_on_any_true_ranges(seed, noise, dropout):
    """True ranges of every sort (none, zero, below the minimum, near and beyond the maximum):
    the measurement is the definition's, computed here ray by ray; in place as well."""
    rng = np.random.default_rng(seed)
    true = rng.choice([0.0, 0.05, 2.0, 9.99, 10.0, 10.01, 10.1, math.inf], size=64)
    true = true + rng.uniform(0, 1e-3, 64) * (true < 9.0)
    lp = params(noise_std_m=noise, dropout_probability=dropout)
    ref, g_ref = np.empty(64), np.random.default_rng(seed)
    for j, t in enumerate(true):
        if dropout > 0 and g_ref.random() < dropout:
            t = math.inf
        if math.isfinite(t) and noise > 0:
            t = max(t + noise * g_ref.standard_normal(), 0.0)
        ref[j] = math.inf if t > 10.0 else t
    out = np.empty(64)
    measure(true, lp, np.random.default_rng(seed), out)
    assert np.array_equal(out, ref)
    measure(true, lp, np.random.default_rng(seed), true)
    assert np.array_equal(true, ref)
