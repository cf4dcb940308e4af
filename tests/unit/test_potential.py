"""Potential field (design §4) and obstacle distances against independent truth.

The repulsion must be minus the gradient of Khatib's potential
``U_rep = 1/2 k_r (1/rho - 1/rho_max)^2`` (eq. 26), checked by central differences of the
potential built here from plain geometry; distances are checked against brute-force sampling
of the obstacle surface.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadfield.navigation.potential import FieldGains, field_command, khatib_magnitude, repulsion
from quadfield.world.shapes import (
    SPHERE,
    distance_to,
    nearest,
    row_for_cylinder,
    row_for_sphere,
)

VERTICAL_CYLINDER = -1
"""Tag of an infinite vertical cylinder in these tests: values (x, y, unused, radius)."""


def signed_distance(kind, values, px, py, pz):
    kinds, data = world((kind, values))
    return distance_to(kinds, data, 0, px, py, pz)


GAINS = FieldGains(
    k_a=3.0, k_r=5.0, k_y=3.0, k_vel=40.0, k_acc=20.0, k_jerk=10.0, k_psi=8.0,
    rho_max_m=3.0, radius_m=0.5, rho_floor_m=1e-3, sum_obstacles=False,
)  # fmt: skip


def world(*obstacles):
    """The world arrays of (tag, values) obstacles, built with the shape builders."""
    rows = []
    for kind, v in obstacles:
        if kind == SPHERE:
            rows.append(row_for_sphere(np.array(v[:3]), v[3]))
        else:
            rows.append(
                row_for_cylinder(np.array([v[0], v[1], 0.0]), np.array([0.0, 0.0, 1.0]), v[3])
            )
    kinds = np.array([k for k, _ in rows], dtype=np.int64)
    data = np.array([r for _, r in rows]).reshape(len(rows), -1) if rows else np.zeros((0, 16))
    return kinds, data


def plain_distance(kind, values, p):
    """Surface distance from plain geometry (no quadfield code)."""
    if kind == SPHERE:
        return math.dist(p, values[:3]) - values[3]
    return math.hypot(p[0] - values[0], p[1] - values[1]) - values[3]


def plain_potential(p, obstacles, gains, total):
    """U_rep of eq. (26) on the inflated obstacles: nearest one, or the sum."""
    rhos = [plain_distance(k, v, p) - gains.radius_m for k, v in obstacles]
    terms = [
        0.5 * gains.k_r * (1 / r - 1 / gains.rho_max_m) ** 2 if r <= gains.rho_max_m else 0.0
        for r in rhos
    ]
    return sum(terms) if total else terms[int(np.argmin(rhos))]


def numeric_force(p, obstacles, gains, total, h=1e-6):
    grad = np.zeros(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        grad[i] = (
            plain_potential(p + e, obstacles, gains, total)
            - plain_potential(p - e, obstacles, gains, total)
        ) / (2 * h)
    return -grad


OBSTACLES = [(VERTICAL_CYLINDER, (3.0, 5.0, 0.0, 1.0)), (SPHERE, (4.0, 4.0, 8.0, 1.0))]


@pytest.mark.parametrize("total", [False, True])
def test_repulsion_is_minus_gradient_of_khatib_potential(total):
    rng = np.random.default_rng(1)
    kinds, data = world(*OBSTACLES)
    gains = GAINS._replace(sum_obstacles=total)
    checked = 0
    for _ in range(400):
        p = rng.uniform([0, 1, 5], [7, 9, 10])
        rhos = [plain_distance(k, v, p) - gains.radius_m for k, v in OBSTACLES]
        if min(rhos) < 0.05 or any(abs(r - gains.rho_max_m) < 1e-3 for r in rhos):
            continue  # keep away from contact and from the kink at rho_max
        if not total and abs(rhos[0] - rhos[1]) < 1e-3:
            continue  # the nearest obstacle switches there: no gradient
        fx, fy, fz, rho = repulsion(*p, kinds, data, gains)
        expected = numeric_force(p, OBSTACLES, gains, total)
        np.testing.assert_allclose([fx, fy, fz], expected, rtol=1e-6, atol=1e-7)
        assert rho == pytest.approx(min(rhos), abs=1e-12)
        checked += 1
    assert checked > 150


def test_repulsion_vanishes_beyond_rho_max_and_is_continuous_there():
    kinds, data = world(OBSTACLES[0])
    axis = np.array([3.0, 5.0])
    for rho in (3.0 + 1e-9, 3.5, 10.0):
        d = 1.0 + 0.5 + rho
        assert repulsion(axis[0] + d, axis[1], 7.0, kinds, data, GAINS)[:3] == (0.0, 0.0, 0.0)
    assert khatib_magnitude(3.0 - 1e-9, GAINS) == pytest.approx(0.0, abs=1e-8)


def test_collision_floors_rho_and_never_divides_by_zero():
    kinds, data = world(OBSTACLES[0])
    inside = repulsion(3.2, 5.0, 7.0, kinds, data, GAINS)  # 0.2 m from the axis
    assert inside[3] == pytest.approx(0.2 - 1.0 - 0.5)
    expected = GAINS.k_r * (1 / 1e-3 - 1 / 3.0) / 1e-6
    assert inside[0] == pytest.approx(expected) and inside[1] == 0.0
    centre = repulsion(3.0, 5.0, 7.0, kinds, data, GAINS)
    assert all(math.isfinite(v) for v in centre)


def test_field_command_is_eq_32_33():
    kinds, data = world()  # no obstacles: pure attraction and damping
    outs = np.array(
        [[1.0, 0.2, 0.1, 0.05], [2.0, -0.3, 0.2, 0.0], [7.5, 0.0, -0.1, 0.3], [3.0, 0.4, 0.0, 0.0]]
    )
    goal = np.array([7.0, 7.0, 7.0, -3.0])
    v1, v2, v3, v4, rho = field_command(outs, goal, kinds, data, GAINS)
    g = GAINS
    for i, v in enumerate((v1, v2, v3)):
        expected = (
            -g.k_a * (outs[i, 0] - goal[i])
            - g.k_vel * outs[i, 1]
            - g.k_acc * outs[i, 2]
            - g.k_jerk * outs[i, 3]
        )
        assert v == pytest.approx(expected)
    # yaw error 3 - (-3) = 6 rad wraps to 6 - 2 pi
    assert v4 == pytest.approx(-g.k_y * (6.0 - 2 * math.pi) - g.k_psi * 0.4)
    assert rho == math.inf


@settings(max_examples=300, deadline=None)
@given(
    p=st.tuples(*[st.floats(-10, 10)] * 3),
    centre=st.tuples(*[st.floats(-5, 5)] * 3),
    radius=st.floats(0.1, 3.0),
    kind=st.sampled_from([SPHERE, VERTICAL_CYLINDER]),
)
def test_distance_matches_brute_force_surface_sampling(p, centre, radius, kind):
    row = (*centre, radius)
    d, nx, ny, nz = signed_distance(kind, row, *p)
    # brute force: nearest of many surface points
    u = np.linspace(0, 2 * np.pi, 721)
    if kind == SPHERE:
        th, ph = np.meshgrid(np.linspace(0, np.pi, 361), u)
        pts = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1).reshape(
            -1, 3
        )
        pts = np.array(centre) + radius * pts
    else:
        pts = np.stack(
            [centre[0] + radius * np.cos(u), centre[1] + radius * np.sin(u), np.full_like(u, p[2])],
            -1,
        )
    brute = np.min(np.linalg.norm(pts - np.array(p), axis=1))
    # Every sample lies on the surface, so brute >= |d|. The closest surface point q lies
    # within a chord c <= h of a sample s (half the grid diagonal; an arc bounds its chord),
    # and s sits c^2 / (2 radius) below the tangent plane at q, so
    # |p - s|^2 = d^2 + c^2 (1 + d / radius) outside and <= d^2 + c^2 inside.
    step = np.pi / 360
    h = radius * step * (math.sqrt(0.5) if kind == SPHERE else 0.5)
    assert abs(d) <= brute + 1e-9
    assert brute <= math.sqrt(d * d + h * h * (1 + max(d, 0.0) / radius)) + 1e-9
    assert math.isclose(math.sqrt(nx * nx + ny * ny + nz * nz), 1.0, rel_tol=1e-12)
    # the gradient points from the closest surface point to p: stepping along it adds distance
    step = 1e-3
    d2 = signed_distance(kind, row, p[0] + step * nx, p[1] + step * ny, p[2] + step * nz)[0]
    if abs(d) > 1e-6 and (kind == SPHERE or math.hypot(p[0] - centre[0], p[1] - centre[1]) > 1e-6):
        assert d2 == pytest.approx(d + step, abs=1e-9)


def test_nearest_obstacle_is_a_min_not_an_argmin():
    kinds, data = world(*OBSTACLES)
    i, d, *_ = nearest(kinds, data, 6.0, 2.0, 8.0)
    assert i == 1 and d == pytest.approx(math.sqrt(8.0) - 1.0)
    i, d, *_ = nearest(kinds, data, 3.0, 7.5, 8.0)
    assert i == 0 and d == pytest.approx(1.5)
