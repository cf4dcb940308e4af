"""Outlines of obstacles in a plane view (xy, xz, yz).

Every shape here is convex, so its view is convex and is traced by its support function: for
each of ``N_DIRECTIONS`` in-plane directions u, the surface point farthest along u, projected.
Inflating by a distance d (the C-obstacle, the influence radius) moves each support point by
d u, which is exactly the support point of the grown shape. The support points are exact for
every shape, so the outline's vertices lie on the true outline; between them it is a chord.
"""

from __future__ import annotations

import math

import numpy as np

from quadfield.world.kinds import (
    BOX,
    BOX_CENTER,
    BOX_HALF,
    BOX_ROTATION,
    CAPSULE,
    CAPSULE_A,
    CAPSULE_B,
    CAPSULE_RADIUS,
    CYLINDER,
    CYLINDER_AXIS,
    CYLINDER_CENTER,
    CYLINDER_HALF_LENGTH,
    CYLINDER_RADIUS,
    HALFSPACE,
    HALFSPACE_NORMAL,
    HALFSPACE_POINT,
    SPHERE,
    SPHERE_CENTER,
    SPHERE_RADIUS,
)

FAR_M = 1000.0
"""Infinite shapes are cut this far out (m); their outline does not set the view's limits."""
PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
N_DIRECTIONS = 256
"""Directions at which an outline is traced (vertices of a round outline)."""


def _perpendicular_pair(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def vector_at(row: np.ndarray, offset: int) -> np.ndarray:
    """The (3,) vector field of an obstacle ``row`` that starts at column ``offset`` (one of
    the ``quadfield.world.kinds`` offsets, row layouts of design §9.1; m for points, unit for
    directions)."""
    return row[offset : offset + 3]


def _halfspace_corners(row: np.ndarray) -> np.ndarray:
    point, normal = vector_at(row, HALFSPACE_POINT), vector_at(row, HALFSPACE_NORMAL)
    e1, e2 = _perpendicular_pair(normal)
    corners = [point + FAR_M * (a * e1 + b * e2) for a in (-1, 1) for b in (-1, 1)]
    return np.array(corners + [c - FAR_M * normal for c in corners])


def support_points(kind: int, row: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(k, 3) points (m) of the obstacle farthest along each of ``directions`` (k, 3) (unit).

    Exact for every shape; infinite cylinders are cut at ``FAR_M`` along their axis and a
    half-space is the box of side 2 ``FAR_M`` behind its plane."""
    e = directions
    if kind == SPHERE:
        return vector_at(row, SPHERE_CENTER) + row[SPHERE_RADIUS] * e
    if kind == CAPSULE:
        a, b = vector_at(row, CAPSULE_A), vector_at(row, CAPSULE_B)
        end = np.where((e @ (b - a) > 0.0)[:, None], b, a)
        return end + row[CAPSULE_RADIUS] * e
    if kind == CYLINDER:
        centre, axis = vector_at(row, CYLINDER_CENTER), vector_at(row, CYLINDER_AXIS)
        radius = row[CYLINDER_RADIUS]
        half = min(row[CYLINDER_HALF_LENGTH], FAR_M)
        along = e @ axis
        radial = e - along[:, None] * axis
        norm = np.linalg.norm(radial, axis=1)
        safe = np.where(norm > 1e-12, norm, 1.0)[:, None]
        rim = np.where((norm > 1e-12)[:, None], radial / safe, 0.0)
        return centre + np.sign(along)[:, None] * half * axis + radius * rim
    if kind == BOX:
        centre, half = vector_at(row, BOX_CENTER), vector_at(row, BOX_HALF)
        R = row[BOX_ROTATION : BOX_ROTATION + 9].reshape(3, 3)
        signs = np.where(e @ R >= 0.0, 1.0, -1.0)  # box-frame signs of each direction
        return centre + (signs * half) @ R.T
    if kind == HALFSPACE:
        corners = _halfspace_corners(row)
        return corners[np.argmax(e @ corners.T, axis=1)]
    raise ValueError(f"unknown obstacle kind {kind}")


def outline(
    kind: int, row: np.ndarray, plane: str, inflate_m: float = 0.0
) -> tuple[np.ndarray, bool]:
    """The obstacle's outline in ``plane`` grown by ``inflate_m`` (m): an (h, 2) convex polygon
    (m), counter-clockwise, and whether it is bounded (an infinite shape's outline should not
    set the view's limits)."""
    i, j = PLANES[plane]
    theta = np.linspace(0.0, 2.0 * math.pi, N_DIRECTIONS, endpoint=False)
    u = np.stack([np.cos(theta), np.sin(theta)], -1)
    e = np.zeros((N_DIRECTIONS, 3))
    e[:, i], e[:, j] = u[:, 0], u[:, 1]
    flat = support_points(kind, row, e)[:, [i, j]]
    bounded = bool(np.all(np.abs(flat) < 0.5 * FAR_M))
    polygon = flat + inflate_m * u
    repeated = np.all(np.abs(polygon - np.roll(polygon, 1, axis=0)) <= 1e-12, axis=1)
    if repeated.all():  # a single point
        return polygon[:1], bounded
    return polygon[~repeated], bounded
