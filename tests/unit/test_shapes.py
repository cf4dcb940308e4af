"""Obstacle shapes (world.shapes): signed distance, gradient, ray casting and culling.

Distances are checked against analytic cases and against brute force: the minimum distance to
a dense sampling of the surface, whose covering radius (the farthest any surface point lies
from a sample) bounds the error. Gradients are checked against central differences of the
distance, rays against the distance field itself (the hit lies on the surface, nothing before
it is inside), and the culled world queries against plain loops over every obstacle.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from quadfield.world import kinds
from quadfield.world.shapes import (
    BOX,
    CAPSULE,
    CYLINDER,
    HALFSPACE,
    KIND_NAMES,
    ROW,
    SPHERE,
    bounding_sphere,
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

INF = math.inf
SETTINGS = settings(max_examples=150, deadline=None)


def world(*shapes):
    return world_from_shapes(shapes)


def dist(shape, p):
    kinds, data = world(shape)
    return distance_to(kinds, data, 0, *map(float, p))


def ray(shape, o, d):
    kinds, data = world(shape)
    return ray_distance(kinds, data, 0, *map(float, o), *map(float, d))


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def rotation_from_quat(q):
    """Rotation matrix (3, 3) of the quaternion q = (w, x, y, z), normalised here."""
    w, x, y, z = unit(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def random_rotation(rng):
    return rotation_from_quat(rng.normal(size=4))


def random_shape(rng, kind):
    """A random obstacle of the given kind, about 1 m in size, near the origin."""
    c = rng.uniform(-1.0, 1.0, 3)
    if kind == SPHERE:
        return row_for_sphere(c, rng.uniform(0.3, 1.5))
    if kind == CYLINDER:
        half = INF if rng.random() < 0.25 else rng.uniform(0.3, 1.5)
        return row_for_cylinder(c, rng.normal(size=3), rng.uniform(0.3, 1.2), half)
    if kind == BOX:
        return row_for_box(c, rng.uniform(0.3, 1.5, 3), random_rotation(rng))
    if kind == HALFSPACE:
        return row_for_halfspace(c, rng.normal(size=3))
    return row_for_capsule(c, c + rng.normal(size=3), rng.uniform(0.3, 1.0))


ALL_KINDS = [SPHERE, CYLINDER, BOX, HALFSPACE, CAPSULE]
KIND_IDS = [KIND_NAMES[k] for k in ALL_KINDS]


# ---------------------------------------------------------------------------------------------
# plain geometry, written without quadfield: membership and surface samples


def plain_inside(shape, p):
    """Whether p is in the closed solid, from the definitions of the shapes."""
    kind, r = shape
    p = np.asarray(p, dtype=float)
    if kind == SPHERE:
        return np.linalg.norm(p - r[0:3]) <= r[3]
    if kind == CYLINDER:
        w = p - r[0:3]
        s = w @ r[3:6]
        return np.linalg.norm(w - s * r[3:6]) <= r[6] and abs(s) <= r[7]
    if kind == BOX:
        local = r[6:15].reshape(3, 3).T @ (p - r[0:3])
        return bool(np.all(np.abs(local) <= r[3:6]))
    if kind == HALFSPACE:
        return (p - r[0:3]) @ r[3:6] <= 0.0
    a, b = r[0:3], r[3:6]
    t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    return np.linalg.norm(p - (a + t * (b - a))) <= r[6]


def frame_of(axis):
    """Two unit vectors completing the unit ``axis`` (3,) to a right-handed frame."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = unit(np.cross(axis, helper))
    return e1, np.cross(axis, e1)


def grid(lo, hi, step):
    """Points from lo to hi inclusive, spaced at most ``step`` apart, and the spacing."""
    n = max(1, math.ceil((hi - lo) / step))
    return np.linspace(lo, hi, n + 1), (hi - lo) / n


def sphere_cap_samples(center, radius, axis, theta_max, step):
    """Samples of the sphere's surface with polar angle <= theta_max about ``axis``, and their
    covering radius: any surface point reaches a sample by a meridian arc of at most
    r d_theta / 2 and then a parallel arc of at most r d_phi / 2."""
    thetas, d_theta = grid(0.0, theta_max, step / radius)
    n_phi = max(3, math.ceil(2 * math.pi * radius / step))
    phis = np.arange(n_phi) * (2 * math.pi / n_phi)
    e1, e2 = frame_of(axis)
    th, ph = np.meshgrid(thetas, phis, indexing="ij")
    th, ph = th.ravel()[:, None], ph.ravel()[:, None]
    pts = center + radius * (np.cos(th) * axis + np.sin(th) * (np.cos(ph) * e1 + np.sin(ph) * e2))
    return pts, 0.5 * radius * (d_theta + 2 * math.pi / n_phi)


def tube_samples(base, axis, radius, s_lo, s_hi, step):
    """Samples of the side of a cylinder (axis through ``base``) for s in [s_lo, s_hi]."""
    ss, d_s = grid(s_lo, s_hi, step)
    n_phi = max(3, math.ceil(2 * math.pi * radius / step))
    phis = np.arange(n_phi) * (2 * math.pi / n_phi)
    e1, e2 = frame_of(axis)
    s, ph = np.meshgrid(ss, phis, indexing="ij")
    s, ph = s.ravel()[:, None], ph.ravel()[:, None]
    pts = base + s * axis + radius * (np.cos(ph) * e1 + np.sin(ph) * e2)
    return pts, 0.5 * (d_s + radius * 2 * math.pi / n_phi)


def disk_samples(center, axis, radius, step):
    """Samples of a flat disk of the given radius and normal ``axis``."""
    rhos, d_rho = grid(0.0, radius, step)
    n_phi = max(3, math.ceil(2 * math.pi * radius / step))
    phis = np.arange(n_phi) * (2 * math.pi / n_phi)
    e1, e2 = frame_of(axis)
    rho, ph = np.meshgrid(rhos, phis, indexing="ij")
    rho, ph = rho.ravel()[:, None], ph.ravel()[:, None]
    pts = center + rho * (np.cos(ph) * e1 + np.sin(ph) * e2)
    return pts, 0.5 * (d_rho + radius * 2 * math.pi / n_phi)


def rectangle_samples(center, u, v, half_u, half_v, step):
    """Samples of the rectangle centre + a u + b v, |a| <= half_u, |b| <= half_v."""
    aa, da = grid(-half_u, half_u, step)
    bb, db = grid(-half_v, half_v, step)
    a, b = np.meshgrid(aa, bb, indexing="ij")
    pts = center + a.ravel()[:, None] * u + b.ravel()[:, None] * v
    return pts, 0.5 * (da + db)


def surface_samples(shape, step, reach):
    """Points on the surface of ``shape`` and their covering radius (m). Unbounded surfaces are
    sampled within ``reach`` of the origin, enough for queries near it."""
    kind, r = shape
    parts = []
    if kind == SPHERE:
        parts.append(sphere_cap_samples(r[0:3], r[3], np.array([0.0, 0.0, 1.0]), math.pi, step))
    elif kind == CYLINDER:
        c, a, radius, half = r[0:3], r[3:6], r[6], r[7]
        if math.isinf(half):
            s_mid = -(c @ a)
            parts.append(tube_samples(c, a, radius, s_mid - reach, s_mid + reach, step))
        else:
            parts.append(tube_samples(c, a, radius, -half, half, step))
            parts.append(disk_samples(c + half * a, a, radius, step))
            parts.append(disk_samples(c - half * a, a, radius, step))
    elif kind == BOX:
        c, h, rot = r[0:3], r[3:6], r[6:15].reshape(3, 3)
        for j in range(3):
            k, m = (j + 1) % 3, (j + 2) % 3
            for sign in (-1.0, 1.0):
                face = c + sign * h[j] * rot[:, j]
                parts.append(rectangle_samples(face, rot[:, k], rot[:, m], h[k], h[m], step))
    elif kind == HALFSPACE:
        p0, n = r[0:3], r[3:6]
        e1, e2 = frame_of(n)
        foot = (p0 @ n) * n  # the plane point nearest the origin
        parts.append(rectangle_samples(foot, e1, e2, reach, reach, step))
    else:
        a, b, radius = r[0:3], r[3:6], r[6]
        length = np.linalg.norm(b - a)
        axis = (b - a) / length
        parts.append(tube_samples(a, axis, radius, 0.0, length, step))
        parts.append(sphere_cap_samples(b, radius, axis, math.pi / 2, step))
        parts.append(sphere_cap_samples(a, radius, -axis, math.pi / 2, step))
    points = np.concatenate([p for p, _ in parts])
    return points, max(c for _, c in parts)


# ---------------------------------------------------------------------------------------------
# analytic cases


@pytest.mark.parametrize(
    ("p", "d", "g"),
    [
        ((1, 2, 7), 2.0, (0, 0, 1)),
        ((4, 6, 3), 3.0, (0.6, 0.8, 0)),
        ((1, 2, 4), -1.0, (0, 0, 1)),
        ((1, 2, 3), -2.0, (1, 0, 0)),  # centre: fixed direction
    ],
)
def test_sphere_distance(p, d, g):
    out = dist(row_for_sphere((1, 2, 3), 2.0), p)
    assert out[0] == pytest.approx(d, abs=1e-14)
    np.testing.assert_allclose(out[1:], g, atol=1e-14)


@pytest.mark.parametrize(
    ("p", "d", "g"),
    [
        ((3, 0, 0), 2.0, (1, 0, 0)),  # side
        ((0, 0, 5), 3.0, (0, 0, 1)),  # cap
        ((0, 0, -5), 3.0, (0, 0, -1)),
        ((4, 0, 6), 5.0, (0.6, 0, 0.8)),  # beyond the rim: to the edge circle (1, 0, 2)
        ((0.5, 0, 0), -0.5, (1, 0, 0)),  # inside, nearest the side
        ((0, 0.2, 1.8), -0.2, (0, 0, 1)),  # inside, nearest the cap
        ((0, 0, 0), -1.0, (1, 0, 0)),  # on the axis: a fixed perpendicular
    ],
)
def test_finite_cylinder_distance(p, d, g):
    out = dist(row_for_cylinder((0, 0, 0), (0, 0, 3), 1.0, 2.0), p)
    assert out[0] == pytest.approx(d, abs=1e-14)
    np.testing.assert_allclose(out[1:], g, atol=1e-14)


def test_infinite_cylinder_distance_ignores_the_axial_position():
    shape = row_for_cylinder((1, 1, 0), (0, 0, 1), 0.5)
    for z in (-1e6, 0.0, 3.0, 1e6):
        out = dist(shape, (1, 3, z))
        assert out[0] == pytest.approx(1.5, abs=1e-14)
        np.testing.assert_allclose(out[1:], (0, 1, 0), atol=1e-14)
    assert dist(shape, (1, 1, 7))[0] == pytest.approx(-0.5)
    np.testing.assert_allclose(dist(shape, (1, 1, 7))[1:], (1, 0, 0))


def test_tilted_cylinder_distance():
    axis = unit((1, 1, 0))
    shape = row_for_cylinder((0, 0, 0), (1, 1, 0), 1.0, 2.0)
    side = np.array([0.0, 0.0, 3.0]) + 0.5 * axis
    out = dist(shape, side)
    assert out[0] == pytest.approx(2.0, abs=1e-14)
    np.testing.assert_allclose(out[1:], (0, 0, 1), atol=1e-14)
    out = dist(shape, 4.0 * axis)
    assert out[0] == pytest.approx(2.0, abs=1e-14)
    np.testing.assert_allclose(out[1:], axis, atol=1e-14)


@pytest.mark.parametrize(
    ("p", "d", "g"),
    [
        ((3, 1, 1), 1.0, (1, 0, 0)),
        ((1, -2, 1), 1.0, (0, -1, 0)),
        ((3, 4, 1), math.sqrt(2), (1 / math.sqrt(2), 1 / math.sqrt(2), 0)),  # edge
        ((3, 4, 5), math.sqrt(3), (1 / math.sqrt(3),) * 3),  # corner
        ((1.5, 1, 1), -0.5, (1, 0, 0)),  # inside: nearest face x = 2
        ((1, 1, 3.5), -0.5, (0, 0, 1)),  # inside: nearest face z = 4
        ((1, 1, 1), -1.0, (1, 0, 0)),  # centre: the first nearest face
    ],
)
def test_box_distance(p, d, g):
    out = dist(row_for_box((1, 1, 1), (1, 2, 3)), p)
    assert out[0] == pytest.approx(d, abs=1e-14)
    np.testing.assert_allclose(out[1:], g, atol=1e-14)


def test_rotated_box_distance():
    quarter_turn_z = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    shape = row_for_box((0, 0, 0), (1, 2, 3), quarter_turn_z)  # box x along world y
    out = dist(shape, (2.5, 0, 0))  # world x is minus the box's y axis: half extent 2
    assert out[0] == pytest.approx(0.5, abs=1e-14)
    np.testing.assert_allclose(out[1:], (1, 0, 0), atol=1e-14)
    out = dist(shape, (0, 1.5, 0))  # world y is the box's x axis: half extent 1
    assert out[0] == pytest.approx(0.5, abs=1e-14)
    np.testing.assert_allclose(out[1:], (0, 1, 0), atol=1e-14)


@pytest.mark.parametrize(
    ("p", "d"), [((5, -3, 3), 2.0), ((0, 0, 1), 0.0), ((0, 0, -1), -2.0), ((9, 9, 1.5), 0.5)]
)
def test_halfspace_distance(p, d):
    out = dist(row_for_halfspace((0, 0, 1), (0, 0, 2)), p)  # the normal is normalised
    assert out[0] == pytest.approx(d, abs=1e-14)
    np.testing.assert_allclose(out[1:], (0, 0, 1))


@pytest.mark.parametrize(
    ("p", "d", "g"),
    [
        ((2, 0, 1), 1.5, (1, 0, 0)),
        ((0, 0, 4), 1.5, (0, 0, 1)),
        ((0, 0, -1), 0.5, (0, 0, -1)),
        ((3, 0, 6), 4.5, (0.6, 0, 0.8)),  # nearest end b = (0, 0, 2)
        ((0.2, 0, 1), -0.3, (1, 0, 0)),
        ((0, 0, 1), -0.5, (1, 0, 0)),  # on the core segment: a fixed perpendicular
    ],
)
def test_capsule_distance(p, d, g):
    out = dist(row_for_capsule((0, 0, 0), (0, 0, 2), 0.5), p)
    assert out[0] == pytest.approx(d, abs=1e-14)
    np.testing.assert_allclose(out[1:], g, atol=1e-14)


def test_capsule_with_equal_end_points_is_a_sphere():
    capsule = row_for_capsule((1, 1, 1), (1, 1, 1), 0.5)
    sphere = row_for_sphere((1, 1, 1), 0.5)
    rng = np.random.default_rng(3)
    for p in rng.uniform(-2, 3, (20, 3)):
        np.testing.assert_allclose(dist(capsule, p), dist(sphere, p), atol=1e-15)
        d = unit(rng.normal(size=3))
        assert ray(capsule, p, d) == pytest.approx(ray(sphere, p, d), abs=1e-14)
    assert dist(capsule, (1, 1, 1)) == (-0.5, 1.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("shape", "o", "d", "t"),
    [
        (row_for_sphere((1, 2, 3), 2.0), (1, 2, 10), (0, 0, -1), 5.0),
        (row_for_sphere((1, 2, 3), 2.0), (3, 2, 10), (0, 0, -1), 7.0),  # tangent
        (row_for_sphere((1, 2, 3), 2.0), (10, 2, 3), (0, 0, 1), INF),
        (row_for_sphere((1, 2, 3), 2.0), (10, 2, 3), (1, 0, 0), INF),  # behind
        (row_for_sphere((1, 2, 3), 2.0), (1, 2, 4), (0, 1, 0), 0.0),  # inside
        (row_for_sphere((1, 2, 3), 2.0), (1, 2, 5), (0, 0, 1), 0.0),  # on the surface
        (row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0, 2.0), (5, 0, 0), (-1, 0, 0), 4.0),
        (row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0, 2.0), (0, 0, 10), (0, 0, -1), 8.0),
        (row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0, 2.0), (0.5, 0.5, -9), (0, 0, 1), 7.0),
        (row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0, 2.0), (5, 0, 3), (-1, 0, 0), INF),
        (row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0, 2.0), (5, 0, 2), (-1, 0, 0), 4.0),  # rim
        (row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0, 2.0), (5, 0, 0), (0, 0, 1), INF),
        (
            row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0, 2.0),
            (1.5, 0, 5),
            tuple(unit((-1, 0, -2))),
            1.5 * math.sqrt(5),  # through the top cap at its centre
        ),
        (row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0, 2.0), (0, 0.5, 1), (1, 0, 0), 0.0),
        (row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0), (0, 0, 100), (0, 0, -1), 0.0),
        (row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0), (5, 0, 100), (-1, 0, 0), 4.0),
        (row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0), (5, 0, 100), (0, 0, -1), INF),
        (row_for_box((1, 1, 1), (1, 2, 3)), (5, 1, 1), (-1, 0, 0), 3.0),
        (row_for_box((1, 1, 1), (1, 2, 3)), (1, 1, -9), (0, 0, 1), 7.0),
        (row_for_box((1, 1, 1), (1, 2, 3)), (5, 10, 1), (-1, 0, 0), INF),
        (row_for_box((1, 1, 1), (1, 2, 3)), (5, 3, 1), (-1, 0, 0), 3.0),  # along a face
        (row_for_box((1, 1, 1), (1, 2, 3)), (1, 1, 1), (0, 0, 1), 0.0),
        (
            row_for_box((0, 0, 0), (1, 1, 1)),
            (3, 3, 0),
            tuple(unit((-1, -1, 0))),
            2 * math.sqrt(2),  # onto the vertical edge x = y = 1
        ),
        (row_for_halfspace((0, 0, 1), (0, 0, 1)), (0, 0, 3), (0, 0, -1), 2.0),
        (row_for_halfspace((0, 0, 1), (0, 0, 1)), (7, 7, 3), (0.6, 0, -0.8), 2.5),
        (row_for_halfspace((0, 0, 1), (0, 0, 1)), (0, 0, 3), (1, 0, 0), INF),
        (row_for_halfspace((0, 0, 1), (0, 0, 1)), (0, 0, 3), (0, 0, 1), INF),
        (row_for_halfspace((0, 0, 1), (0, 0, 1)), (0, 0, -3), (0, 0, 1), 0.0),
        (row_for_capsule((0, 0, 0), (0, 0, 2), 0.5), (3, 0, 1), (-1, 0, 0), 2.5),
        (row_for_capsule((0, 0, 0), (0, 0, 2), 0.5), (0, 0, 5), (0, 0, -1), 2.5),
        (row_for_capsule((0, 0, 0), (0, 0, 2), 0.5), (0, 0, -5), (0, 0, 1), 4.5),
        (row_for_capsule((0, 0, 0), (0, 0, 2), 0.5), (3, 0, 2.3), (-1, 0, 0), 2.6),  # end ball
        (row_for_capsule((0, 0, 0), (0, 0, 2), 0.5), (3, 0, 3), (-1, 0, 0), INF),
        (row_for_capsule((0, 0, 0), (0, 0, 2), 0.5), (0.1, 0, 1), (0, 1, 0), 0.0),
    ],
)
def test_ray_known_hits(shape, o, d, t):
    got = ray(shape, o, d)
    if math.isinf(t):
        assert got == INF
    else:
        assert got == pytest.approx(t, abs=1e-12)


def test_bounding_spheres():
    kinds, data = world(
        row_for_sphere((1, 2, 3), 0.5),
        row_for_cylinder((0, 0, 0), (0, 1, 0), 3.0, 4.0),
        row_for_cylinder((0, 0, 0), (0, 1, 0), 3.0),
        row_for_box((1, 1, 1), (1, 2, 2)),
        row_for_halfspace((0, 0, 1), (0, 0, 1)),
        row_for_capsule((0, 0, 0), (0, 0, 4), 1.0),
    )
    expect = [(1, 2, 3, 0.5), (0, 0, 0, 5), (0, 0, 0, INF), (1, 1, 1, 3), (0, 0, 1, INF)]
    expect.append((0, 0, 2, 3))
    for i, e in enumerate(expect):
        assert bounding_sphere(kinds, data, i) == pytest.approx(e)


@pytest.mark.parametrize("kind", ALL_KINDS, ids=KIND_IDS)
def test_bounding_sphere_contains_the_surface(kind):
    rng = np.random.default_rng(kind)
    for _ in range(5):
        shape = random_shape(rng, kind)
        kinds, data = world(shape)
        cx, cy, cz, radius = bounding_sphere(kinds, data, 0)
        if math.isinf(radius):
            assert kind in (CYLINDER, HALFSPACE)
            continue
        points, _ = surface_samples(shape, 0.1, 3.0)
        assert np.max(np.linalg.norm(points - (cx, cy, cz), axis=1)) <= radius + 1e-12


# ---------------------------------------------------------------------------------------------
# brute force: dense surface samples, finite differences


def query_points(rng, shape, n):
    """Random points around the shape, some of them inside."""
    kinds, data = world(shape)
    cx, cy, cz, radius = bounding_sphere(kinds, data, 0)
    reach = 2.5 if math.isinf(radius) else radius + 1.0
    centre = np.zeros(3) if math.isinf(radius) else np.array([cx, cy, cz])
    return centre + rng.uniform(-reach, reach, (n, 3))


@pytest.mark.parametrize("kind", ALL_KINDS, ids=KIND_IDS)
def test_distance_matches_dense_surface_sampling(kind):
    rng = np.random.default_rng(10 + kind)
    for _ in range(4):
        shape = random_shape(rng, kind)
        points, cover = surface_samples(shape, 0.02, 5.0)
        for p in query_points(rng, shape, 40):
            d = dist(shape, p)[0]
            sampled = float(np.min(np.linalg.norm(points - p, axis=1)))
            # every sample is on the surface (so no closer than |d|), and the closest surface
            # point is within the covering radius of one
            assert abs(d) <= sampled + 1e-12
            assert sampled <= abs(d) + cover + 1e-12
            assert (d <= 0.0) == plain_inside(shape, p) or abs(d) < 1e-12


def smooth_here(shape, p, margin=1e-3):
    """Whether the distance field is smooth around p: outside a convex solid it always is
    (away from the surface); inside, points near the medial set are left out."""
    kind, r = shape
    d = dist(shape, p)[0]
    if abs(d) < margin:
        return False
    if d > 0 or kind == HALFSPACE:
        return True
    if kind == SPHERE:
        return np.linalg.norm(p - r[0:3]) > margin
    if kind == CYLINDER:
        w = p - r[0:3]
        s = w @ r[3:6]
        rho = np.linalg.norm(w - s * r[3:6])
        return rho > margin and abs((rho - r[6]) - (abs(s) - r[7])) > margin
    if kind == BOX:
        local = r[6:15].reshape(3, 3).T @ (p - r[0:3])
        e = np.sort(np.abs(local) - r[3:6])
        return e[2] - e[1] > margin and np.min(np.abs(local)) > margin
    a, b = r[0:3], r[3:6]
    t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    return np.linalg.norm(p - (a + t * (b - a))) > margin


@pytest.mark.parametrize("kind", ALL_KINDS, ids=KIND_IDS)
def test_gradient_matches_central_differences(kind):
    rng = np.random.default_rng(20 + kind)
    h = 1e-6
    checked = 0
    for _ in range(6):
        shape = random_shape(rng, kind)
        for p in query_points(rng, shape, 40):
            if not smooth_here(shape, p):
                continue
            g = np.array(dist(shape, p)[1:])
            fd = np.array(
                [
                    (dist(shape, p + h * e)[0] - dist(shape, p - h * e)[0]) / (2 * h)
                    for e in np.eye(3)
                ]
            )
            np.testing.assert_allclose(g, fd, atol=1e-6)
            checked += 1
    assert checked > 100


@pytest.mark.parametrize("kind", ALL_KINDS, ids=KIND_IDS)
def test_rigid_motion_moves_distance_and_rays_along(kind):
    """A shape moved by a rotation Q and a shift keeps its distances and ray lengths;
    gradients turn with Q."""
    rng = np.random.default_rng(30 + kind)
    for _ in range(5):
        shape = random_shape(rng, kind)
        q, shift = random_rotation(rng), rng.uniform(-3, 3, 3)
        moved = moved_shape(shape, q, shift)
        for p in query_points(rng, shape, 20):
            a, b = dist(shape, p), dist(moved, q @ p + shift)
            assert b[0] == pytest.approx(a[0], abs=1e-12)
            if smooth_here(shape, p):
                np.testing.assert_allclose(b[1:], q @ np.array(a[1:]), atol=1e-9)
            d = unit(rng.normal(size=3))
            ta, tb = ray(shape, p, d), ray(moved, q @ p + shift, q @ d)
            assert (math.isinf(ta) and math.isinf(tb)) or tb == pytest.approx(ta, abs=1e-9)


def moved_shape(shape, q, shift):
    kind, r = shape
    if kind == SPHERE:
        return row_for_sphere(q @ r[0:3] + shift, r[3])
    if kind == CYLINDER:
        return row_for_cylinder(q @ r[0:3] + shift, q @ r[3:6], r[6], r[7])
    if kind == BOX:
        return row_for_box(q @ r[0:3] + shift, r[3:6], q @ r[6:15].reshape(3, 3))
    if kind == HALFSPACE:
        return row_for_halfspace(q @ r[0:3] + shift, q @ r[3:6])
    return row_for_capsule(q @ r[0:3] + shift, q @ r[3:6] + shift, r[6])


# ---------------------------------------------------------------------------------------------
# properties (hypothesis)

coord = st.floats(-4.0, 4.0, allow_nan=False, allow_subnormal=False)
size = st.floats(0.05, 3.0, allow_nan=False)
vec3 = st.tuples(coord, coord, coord)


@st.composite
def directions(draw):
    v = np.array(draw(st.tuples(*[st.floats(-1.0, 1.0, allow_subnormal=False)] * 3)))
    assume(np.linalg.norm(v) > 0.1)
    return unit(v)


@st.composite
def shapes(draw):
    kind = draw(st.sampled_from(ALL_KINDS))
    c = draw(vec3)
    if kind == SPHERE:
        return row_for_sphere(c, draw(size))
    if kind == CYLINDER:
        half = draw(st.one_of(size, st.just(INF)))
        return row_for_cylinder(c, draw(directions()), draw(size), half)
    if kind == BOX:
        quat = np.array(draw(st.tuples(*[st.floats(-1.0, 1.0, allow_subnormal=False)] * 4)))
        assume(np.linalg.norm(quat) > 0.1)
        extents = draw(st.tuples(size, size, size))
        return row_for_box(c, extents, rotation_from_quat(quat))
    if kind == HALFSPACE:
        return row_for_halfspace(c, draw(directions()))
    b = np.array(c) + draw(st.floats(0.0, 3.0)) * draw(directions())
    return row_for_capsule(c, b, draw(size))


@SETTINGS
@given(shapes(), vec3, vec3)
def test_distance_is_1_lipschitz(shape, p, q):
    dp, dq = dist(shape, p)[0], dist(shape, q)[0]
    assert abs(dp - dq) <= math.dist(p, q) + 1e-12


@SETTINGS
@given(shapes(), vec3)
def test_gradient_is_a_unit_vector(shape, p):
    _, nx, ny, nz = dist(shape, p)
    assert math.sqrt(nx * nx + ny * ny + nz * nz) == pytest.approx(1.0, abs=1e-12)


@SETTINGS
@given(shapes(), vec3, st.floats(1e-6, 1e-2))
def test_distance_grows_along_the_gradient_outside(shape, p, h):
    """Outside a convex solid, a step h along the gradient keeps the closest point and adds
    exactly h to the distance."""
    d, nx, ny, nz = dist(shape, p)
    assume(d > 1e-9)
    stepped = dist(shape, (p[0] + h * nx, p[1] + h * ny, p[2] + h * nz))[0]
    assert stepped == pytest.approx(d + h, abs=1e-12)


@SETTINGS
@given(shapes(), vec3, directions())
def test_ray_hit_lies_on_the_surface_and_nothing_before_it_is_inside(shape, o, d):
    """The hit is on the surface and the samples before it (all samples of a miss) are outside.

    "Outside" allows 1e-12 m of rounding: a ray sliding along a face (which hypothesis finds)
    has true distance 0 or 1e-59 m there, computed as 0.0 or -1e-17 m."""
    d0 = dist(shape, o)[0]
    t = ray(shape, o, d)
    if d0 <= 0.0:
        assert t == 0.0
        return
    assume(d0 > 1e-9)
    if math.isinf(t):
        span = 30.0  # every bounded test shape lies within 13 m of the origin, o within 7 m
        for s in np.linspace(0.0, span, 301):
            assert dist(shape, np.asarray(o) + s * d)[0] > -1e-12
        return
    assert t >= d0 - 1e-12  # no surface point is nearer than the distance
    hit = np.asarray(o) + t * d
    assert abs(dist(shape, hit)[0]) < 1e-9 * max(1.0, float(np.max(np.abs(hit))))
    for fraction in (0.0, 0.25, 0.5, 0.75, 0.9, 0.99):
        assert dist(shape, np.asarray(o) + fraction * t * d)[0] > -1e-12


def interior_point(shape):
    """A point inside the solid: the bounding centre (the plane point minus the normal for a
    half-space)."""
    kind, r = shape
    kinds, data = world(shape)
    if kind == HALFSPACE:
        return r[0:3] - r[3:6]
    return np.array(bounding_sphere(kinds, data, 0)[:3])


@SETTINGS
@given(shapes(), vec3, st.floats(0.0, 0.999), directions())
def test_ray_from_inside_is_zero(shape, p, fraction, d):
    """Points between an interior point and the closest surface point of p are inside
    (convexity); from each of them every ray starts at t = 0."""
    dd, nx, ny, nz = dist(shape, p)
    foot = np.asarray(p) - dd * np.array([nx, ny, nz])
    centre = interior_point(shape)
    o = centre + fraction * (foot - centre)
    assert dist(shape, o)[0] <= 1e-12
    assert ray(shape, o, d) == 0.0


# ---------------------------------------------------------------------------------------------
# world queries: culling must not change the result


def random_world(rng, n):
    kinds = rng.choice([SPHERE, CYLINDER, BOX, CAPSULE], size=n)
    shapes_ = []
    for k in kinds:
        kind, r = random_shape(rng, k)
        shift = rng.uniform(-15, 15, 3)
        if kind == CAPSULE:
            r[0:3] += shift
            r[3:6] += shift
        else:
            r[0:3] += shift
        shapes_.append((kind, r))
    shapes_.append(row_for_halfspace((0.0, 0.0, -20.0), (0.0, 0.0, 1.0)))  # a floor
    return world_from_shapes(shapes_)


def test_nearest_equals_the_plain_minimum():
    rng = np.random.default_rng(40)
    kinds, data = random_world(rng, 150)
    for p in rng.uniform(-18, 18, (300, 3)):
        expect = min(
            ((distance_to(kinds, data, i, *p), i) for i in range(len(kinds))),
            key=lambda x: (x[0][0], x[1]),
        )
        got = nearest(kinds, data, *p)
        assert got[0] == expect[1]
        assert got[1:] == expect[0]


def test_cast_ray_equals_the_plain_minimum():
    rng = np.random.default_rng(41)
    kinds, data = random_world(rng, 150)
    hits = 0
    for o, d in zip(rng.uniform(-18, 18, (500, 3)), rng.normal(size=(500, 3)), strict=True):
        d = unit(d)
        max_range = float(rng.choice([5.0, 20.0, INF]))
        ts = [ray_distance(kinds, data, i, *o, *d) for i in range(len(kinds))]
        i_min = int(np.argmin(ts))
        expect = (ts[i_min], i_min) if ts[i_min] <= min(max_range, 1e300) else (INF, -1)
        assert cast_ray(kinds, data, *o, *d, max_range) == expect
        hits += expect[1] >= 0
    assert 100 < hits < 500


def test_cast_ray_range_is_inclusive():
    kinds, data = world(row_for_sphere((0, 0, 0), 1.0))
    assert cast_ray(kinds, data, 5.0, 0.0, 0.0, -1.0, 0.0, 0.0, 4.0) == (4.0, 0)
    assert cast_ray(kinds, data, 5.0, 0.0, 0.0, -1.0, 0.0, 0.0, 3.999) == (INF, -1)


def test_ties_go_to_the_first_obstacle():
    kinds, data = world(row_for_sphere((0, 0, 0), 1.0), row_for_sphere((0, 0, 0), 1.0))
    assert cast_ray(kinds, data, 5.0, 0.0, 0.0, -1.0, 0.0, 0.0, INF) == (4.0, 0)
    assert nearest(kinds, data, 5.0, 0.0, 0.0)[0] == 0


def test_empty_world():
    kinds, data = world_from_shapes([])
    assert kinds.shape == (0,) and data.shape == (0, ROW)
    assert nearest(kinds, data, 1.0, 2.0, 3.0) == (-1, INF, 0.0, 0.0, 0.0)
    assert cast_ray(kinds, data, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, INF) == (INF, -1)


def test_unknown_kind_never_hits_and_has_no_distance():
    kinds = np.array([7], dtype=np.int64)
    data = np.zeros((1, ROW))
    assert math.isnan(distance_to(kinds, data, 0, 1.0, 0.0, 0.0)[0])
    assert ray_distance(kinds, data, 0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0) == INF


# ---------------------------------------------------------------------------------------------
# builders


def test_builders_store_the_documented_layout():
    kind, row = row_for_cylinder((1, 2, 3), (0, 0, -2), 0.5, 4.0)
    assert kind == CYLINDER and row.shape == (ROW,)
    np.testing.assert_array_equal(row[:8], [1, 2, 3, 0, 0, -1, 0.5, 4.0])
    assert not row[8:].any()
    assert row_for_cylinder((0, 0, 0), (1, 0, 0), 1.0)[1][7] == INF
    rot = rotation_from_quat((0.9, 0.1, -0.3, 0.2))
    kind, row = row_for_box((1, 2, 3), (0.1, 0.2, 0.3), rot)
    assert kind == BOX
    np.testing.assert_allclose(row[6:15].reshape(3, 3), rot, atol=1e-15)
    np.testing.assert_array_equal(row[:6], [1, 2, 3, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(row_for_box((0, 0, 0), (1, 1, 1))[1][6:15], np.eye(3).ravel())
    kind, row = row_for_halfspace((0, 0, 0), (3, 0, 4))
    assert kind == HALFSPACE
    np.testing.assert_allclose(row[3:6], (0.6, 0, 0.8))
    kind, row = row_for_capsule((1, 2, 3), (4, 5, 6), 0.25)
    assert kind == CAPSULE
    np.testing.assert_array_equal(row[:7], [1, 2, 3, 4, 5, 6, 0.25])
    kind, row = row_for_sphere((1, 2, 3), 4)
    assert kind == SPHERE
    np.testing.assert_array_equal(row, [1, 2, 3, 4] + [0] * 12)


def test_named_columns_are_the_documented_layout():
    """The column offsets of ``world.kinds`` sit where the builders put each field (the layout
    pinned by number in the test above), and no two fields of a kind overlap."""
    widths = {
        SPHERE: {"SPHERE_CENTER": 3, "SPHERE_RADIUS": 1},
        CYLINDER: {
            "CYLINDER_CENTER": 3,
            "CYLINDER_AXIS": 3,
            "CYLINDER_RADIUS": 1,
            "CYLINDER_HALF_LENGTH": 1,
        },
        BOX: {"BOX_CENTER": 3, "BOX_HALF": 3, "BOX_ROTATION": 9},
        HALFSPACE: {"HALFSPACE_POINT": 3, "HALFSPACE_NORMAL": 3},
        CAPSULE: {"CAPSULE_A": 3, "CAPSULE_B": 3, "CAPSULE_RADIUS": 1},
    }
    for fields in widths.values():
        used = [
            c
            for name, w in fields.items()
            for c in range(getattr(kinds, name), getattr(kinds, name) + w)
        ]
        assert len(used) == len(set(used)) and max(used) < ROW
    _, row = row_for_sphere((1, 2, 3), 4)
    assert list(row[kinds.SPHERE_CENTER : kinds.SPHERE_CENTER + 3]) == [1, 2, 3]
    assert row[kinds.SPHERE_RADIUS] == 4
    _, row = row_for_cylinder((1, 2, 3), (0, 0, -2), 0.5, 4.0)
    assert list(row[kinds.CYLINDER_CENTER : kinds.CYLINDER_CENTER + 3]) == [1, 2, 3]
    assert list(row[kinds.CYLINDER_AXIS : kinds.CYLINDER_AXIS + 3]) == [0, 0, -1]
    assert (row[kinds.CYLINDER_RADIUS], row[kinds.CYLINDER_HALF_LENGTH]) == (0.5, 4.0)
    rot = rotation_from_quat((0.9, 0.1, -0.3, 0.2))
    _, row = row_for_box((1, 2, 3), (0.1, 0.2, 0.3), rot)
    assert list(row[kinds.BOX_CENTER : kinds.BOX_CENTER + 3]) == [1, 2, 3]
    assert list(row[kinds.BOX_HALF : kinds.BOX_HALF + 3]) == [0.1, 0.2, 0.3]
    np.testing.assert_allclose(
        row[kinds.BOX_ROTATION : kinds.BOX_ROTATION + 9].reshape(3, 3), rot, atol=1e-15
    )
    _, row = row_for_halfspace((7, 8, 9), (3, 0, 4))
    assert list(row[kinds.HALFSPACE_POINT : kinds.HALFSPACE_POINT + 3]) == [7, 8, 9]
    np.testing.assert_allclose(
        row[kinds.HALFSPACE_NORMAL : kinds.HALFSPACE_NORMAL + 3], (0.6, 0, 0.8)
    )
    _, row = row_for_capsule((1, 2, 3), (4, 5, 6), 0.25)
    assert list(row[kinds.CAPSULE_A : kinds.CAPSULE_A + 3]) == [1, 2, 3]
    assert list(row[kinds.CAPSULE_B : kinds.CAPSULE_B + 3]) == [4, 5, 6]
    assert row[kinds.CAPSULE_RADIUS] == 0.25


def test_near_rotation_is_projected_onto_a_rotation():
    rot = rotation_from_quat((0.5, 0.5, -0.5, 0.1)) + 3e-10
    _, row = row_for_box((0, 0, 0), (1, 1, 1), rot)
    stored = row[6:15].reshape(3, 3)
    np.testing.assert_allclose(stored.T @ stored, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(stored, rot, atol=2e-9)


NAN = math.nan
BAD_BUILDS = [
    (lambda: row_for_sphere((0, 0, 0), 0.0), "radius must be positive"),
    (lambda: row_for_sphere((0, 0, 0), -1.0), "radius must be positive"),
    (lambda: row_for_sphere((0, 0, 0), NAN), "radius must not be NaN"),
    (lambda: row_for_sphere((0, 0, 0), INF), "radius must be finite"),
    (lambda: row_for_sphere((0, NAN, 0), 1.0), "center must be finite"),
    (lambda: row_for_sphere((0, 0), 1.0), r"center must have shape \(3,\)"),
    (lambda: row_for_sphere((0, 0, 0), "big"), "radius must be a number"),
    (lambda: row_for_cylinder((0, 0, 0), (0, 0, 0), 1.0), "axis must be a non-zero vector"),
    (lambda: row_for_cylinder((0, 0, 0), (0, INF, 1), 1.0), "axis must be finite"),
    (lambda: row_for_cylinder((0, 0, 0), (0, 0, 1), 0.0), "cylinder radius must be positive"),
    (lambda: row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0, 0.0), "half_length must be positive"),
    (lambda: row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0, -INF), "half_length must be finite"),
    (lambda: row_for_cylinder((0, 0, 0), (0, 0, 1), 1.0, NAN), "half_length must not be NaN"),
    (lambda: row_for_box((0, 0, 0), (1, 0, 1)), "half_extents must all be positive"),
    (lambda: row_for_box((0, 0, 0), (1, -1, 1)), "half_extents must all be positive"),
    (lambda: row_for_box((0, 0, 0), (1, NAN, 1)), "half_extents must be finite"),
    (lambda: row_for_box((0, 0, 0), (1, 1, 1), np.eye(2)), r"rotation must have shape \(3, 3\)"),
    (lambda: row_for_box((0, 0, 0), (1, 1, 1), 2 * np.eye(3)), "rotation must be orthonormal"),
    (lambda: row_for_box((0, 0, 0), (1, 1, 1), np.eye(3) + 1e-8), "orthonormal"),
    (lambda: row_for_box((0, 0, 0), (1, 1, 1), np.diag([1, 1, -1])), "determinant \\+1"),
    (lambda: row_for_box((0, 0, 0), (1, 1, 1), np.full((3, 3), NAN)), "rotation must be finite"),
    (lambda: row_for_halfspace((0, 0, 0), (0, 0, 0)), "normal must be a non-zero vector"),
    (lambda: row_for_halfspace((0, 0, NAN), (0, 0, 1)), "point must be finite"),
    (lambda: row_for_capsule((0, 0, 0), (0, 0, 1), 0.0), "capsule radius must be positive"),
    (lambda: row_for_capsule((0, 0, 0), (0, 0, INF), 1.0), "capsule b must be finite"),
    (lambda: world_from_shapes([(9, np.zeros(ROW))]), "unknown kind 9"),
    (lambda: world_from_shapes([(SPHERE, np.zeros(8))]), r"row must have shape \(16,\)"),
]


@pytest.mark.parametrize(("build", "message"), BAD_BUILDS)
def test_builders_refuse_bad_input(build, message):
    with pytest.raises(ValueError, match=message):
        build()


# ---------------------------------------------------------------------------------------------
# the same results without the compiler


def sample_world():
    return world(
        row_for_sphere((0, 0, 0), 1.0),
        row_for_cylinder((3, 0, 0), (1, 2, 3), 0.5, 1.5),
        row_for_cylinder((-3, 1, 0), (0, 1, 1), 0.4),
        row_for_box((0, 3, 0), (1, 2, 0.5), rotation_from_quat((0.9, 0.2, 0.3, -0.1))),
        row_for_halfspace((0, 0, -4), (0.1, 0, 1)),
        row_for_capsule((-3, -3, 0), (-2, -3, 2), 0.5),
    )


CASES = [
    ((0.2, 0.1, 0.3), (0.6, 0.0, 0.8)),
    ((5.0, 1.0, 2.0), (-1.0, 0.0, 0.0)),
    ((-6.0, -3.0, 1.0), (1.0, 0.0, 0.0)),
    ((0.0, 8.0, 0.2), (0.0, -1.0, 0.0)),
    ((1.0, -2.0, 6.0), (0.0, 0.0, -1.0)),
    ((3.0, 0.0, 0.0), (0.0, 0.6, -0.8)),
]


def compiled_results():
    kinds, data = sample_world()
    out = []
    for o, d in CASES:
        for i in range(len(kinds)):
            out.append(list(distance_to(kinds, data, i, *o)))
            out.append([ray_distance(kinds, data, i, *o, *d)])
            out.append(list(bounding_sphere(kinds, data, i)))
        out.append(list(nearest(kinds, data, *o)))
        out.append(list(cast_ray(kinds, data, *o, *d, 10.0)))
    return out


def python_function(f):
    return getattr(f, "py_func", f)


def test_py_func_matches_compiled():
    kinds, data = sample_world()
    for o, d in CASES:
        for i in range(len(kinds)):
            assert python_function(distance_to)(kinds, data, i, *o) == pytest.approx(
                distance_to(kinds, data, i, *o), abs=1e-15
            )
            assert python_function(ray_distance)(kinds, data, i, *o, *d) == pytest.approx(
                ray_distance(kinds, data, i, *o, *d), abs=1e-15
            )
            assert python_function(bounding_sphere)(kinds, data, i) == pytest.approx(
                bounding_sphere(kinds, data, i), abs=1e-15
            )
        assert python_function(nearest)(kinds, data, *o) == pytest.approx(
            nearest(kinds, data, *o), abs=1e-15
        )
        assert python_function(cast_ray)(kinds, data, *o, *d, 10.0) == pytest.approx(
            cast_ray(kinds, data, *o, *d, 10.0), abs=1e-15
        )


def test_without_jit_in_a_fresh_interpreter():
    """Every kernel, helpers included, run as plain Python (NUMBA_DISABLE_JIT=1)."""
    script = (
        "import json, sys\n"
        "sys.path[:0] = json.loads(sys.argv[1])\n"
        "import test_shapes\n"
        "print(json.dumps(test_shapes.compiled_results()))\n"
    )
    here = os.path.dirname(os.path.abspath(__file__))
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    proc = subprocess.run(
        [sys.executable, "-c", script, json.dumps([here, *sys.path])],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    plain = json.loads(proc.stdout.strip().splitlines()[-1])
    compiled = compiled_results()
    assert len(plain) == len(compiled)
    for a, b in zip(plain, compiled, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)
