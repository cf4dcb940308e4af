"""Obstacle outlines in plane views: exact support points, checked against sampled solids."""

import math

import numpy as np
import pytest

from quadfield.viz.outlines import N_DIRECTIONS, PLANES, outline, support_points
from quadfield.world.shapes import (
    CAPSULE,
    distance_to,
    row_for_box,
    row_for_capsule,
    row_for_cylinder,
    row_for_halfspace,
    row_for_sphere,
)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _bounded_shapes(rng: np.random.Generator) -> list[tuple[int, np.ndarray]]:
    return [
        row_for_sphere([1.0, -2.0, 0.5], 0.7),
        row_for_box([0.5, 1.0, -1.0], [0.3, 0.8, 0.5], _rotation(rng)),
        row_for_capsule([0.0, 0.0, 0.0], [1.0, 2.0, -0.5], 0.4),
        row_for_cylinder([2.0, 0.0, 1.0], rng.normal(size=3), 0.5, 1.2),
    ]


def _solid_samples(kind: int, row: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Points of the solid by rejection sampling with the exact signed distance."""
    kinds, data = np.array([kind]), row[None, :]
    centre = 0.5 * (row[:3] + row[3:6]) if kind == CAPSULE else row[:3]
    pts = centre + rng.uniform(-2.5, 2.5, size=(100_000, 3))  # a cube around every test shape
    inside = [distance_to(kinds, data, 0, *p)[0] <= 0.0 for p in pts]
    return pts[np.array(inside)]


@pytest.mark.parametrize("index", range(4))
def test_support_points_lie_on_the_surface_and_bound_the_solid(index: int) -> None:
    rng = np.random.default_rng(7 + index)
    kind, row = _bounded_shapes(rng)[index]
    directions = rng.normal(size=(200, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    support = support_points(kind, row, directions)
    kinds, data = np.array([kind]), row[None, :]
    for p in support:
        assert abs(distance_to(kinds, data, 0, *p)[0]) < 1e-9
    samples = _solid_samples(kind, row, rng)
    assert len(samples) > 500
    reach = samples @ directions.T  # (m, k): no sampled point lies beyond the support plane
    assert np.all(reach.max(axis=0) <= np.einsum("ij,ij->i", support, directions) + 1e-9)


def _is_convex_ccw(polygon: np.ndarray) -> bool:
    edges = np.roll(polygon, -1, axis=0) - polygon
    turns = (
        edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1]
        - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    )
    return bool(np.all(turns >= -1e-12))


@pytest.mark.parametrize("inflate", [0.0, 0.25, 1.5])
@pytest.mark.parametrize("plane", sorted(PLANES))
def test_sphere_outline_is_its_grown_circle(plane: str, inflate: float) -> None:
    kind, row = row_for_sphere([1.0, -2.0, 0.5], 0.7)
    polygon, bounded = outline(kind, row, plane, inflate)
    i, j = PLANES[plane]
    radii = np.linalg.norm(polygon - row[[i, j]], axis=1)
    np.testing.assert_allclose(radii, 0.7 + inflate, atol=1e-12)
    assert bounded and len(polygon) == N_DIRECTIONS and _is_convex_ccw(polygon)


def test_axis_aligned_box_outline_is_its_rectangle_and_grows_by_the_distance() -> None:
    kind, row = row_for_box([1.0, 2.0, 3.0], [0.5, 0.25, 2.0])
    polygon, _ = outline(kind, row, "xz")
    assert sorted(map(tuple, np.round(polygon, 12))) == [
        (0.5, 1.0),
        (0.5, 5.0),
        (1.5, 1.0),
        (1.5, 5.0),
    ]
    grown, _ = outline(kind, row, "xz", 0.3)
    # every vertex lies at exactly 0.3 m from the rectangle [0.5, 1.5] x [1, 5]
    dx = np.maximum(np.abs(grown[:, 0] - 1.0) - 0.5, 0.0)
    dz = np.maximum(np.abs(grown[:, 1] - 3.0) - 2.0, 0.0)
    np.testing.assert_allclose(np.hypot(dx, dz), 0.3, atol=1e-12)
    assert _is_convex_ccw(grown)


@pytest.mark.parametrize("index", range(4))
def test_outline_contains_the_projected_solid(index: int) -> None:
    rng = np.random.default_rng(11 + index)
    kind, row = _bounded_shapes(rng)[index]
    samples = _solid_samples(kind, row, rng)
    for plane, (i, j) in PLANES.items():
        polygon, bounded = outline(kind, row, plane)
        assert bounded and _is_convex_ccw(polygon)
        edges = np.roll(polygon, -1, axis=0) - polygon
        rel = samples[:, None, [i, j]] - polygon[None, :, :]
        cross = edges[None, :, 0] * rel[:, :, 1] - edges[None, :, 1] * rel[:, :, 0]
        lengths = np.linalg.norm(edges, axis=1)
        # inside every edge, up to the chord's sagitta for round outlines
        sagitta = 3.0 * (1 - math.cos(math.pi / N_DIRECTIONS))
        assert np.all(cross / lengths >= -sagitta)


def test_infinite_shapes_are_unbounded_and_cut_far_out() -> None:
    kind, row = row_for_cylinder([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.5)
    top, bounded = outline(kind, row, "xy")
    np.testing.assert_allclose(np.linalg.norm(top, axis=1), 0.5, atol=1e-12)
    assert bounded  # seen from above an infinite vertical cylinder is its circle
    side, bounded = outline(kind, row, "xz")
    assert not bounded and side[:, 1].max() == pytest.approx(1000.0)
    kind, row = row_for_halfspace([0.0, 0.0, 0.0], [0.0, 1.0, 1.0])
    _, bounded = outline(kind, row, "yz")
    assert not bounded
