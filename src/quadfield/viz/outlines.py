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
    ROW,
    SPHERE,
    SPHERE_CENTER,
    SPHERE_RADIUS,
)

FAR_M = 1000.0
"""Infinite shapes are cut this far out (m); their outline does not set the view's limits."""
PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
N_DIRECTIONS = 256
"""Directions at which an outline is traced (vertices of a round outline)."""


def _perpendicular_pairs(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (m, 3) each perpendicular to each of ``axes`` (m, 3) (unit) and to
    each other."""
    helper = np.where((np.abs(axes[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    e1 = np.cross(axes, helper)
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    return e1, np.cross(axes, e1)


def vector_at(row: np.ndarray, offset: int) -> np.ndarray:
    """The (3,) vector field of an obstacle ``row`` that starts at column ``offset`` (one of
    the ``quadfield.world.kinds`` offsets, row layouts of design §9.1; m for points, unit for
    directions). Given rows (m, 16), the (m, 3) fields of every row."""
    return row[..., offset : offset + 3]


def _halfspace_corners(rows: np.ndarray) -> np.ndarray:
    """(m, 8, 3) corners (m) of the box of side 2 ``FAR_M`` behind each half-space's plane."""
    point, normal = vector_at(rows, HALFSPACE_POINT), vector_at(rows, HALFSPACE_NORMAL)
    e1, e2 = _perpendicular_pairs(normal)
    front = [point + FAR_M * (a * e1 + b * e2) for a in (-1, 1) for b in (-1, 1)]
    return np.stack(front + [c - FAR_M * normal for c in front], axis=1)


def support_points_of(kind: int, rows: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(m, k, 3) the points (m) of each of ``m`` obstacles of one ``kind`` (``rows`` (m, 16))
    farthest along each of ``directions`` (k, 3) (unit); vectorized ``support_points``."""
    rows = np.asarray(rows, dtype=float).reshape(-1, ROW)
    e = np.asarray(directions, dtype=float).reshape(-1, 3)
    m = len(rows)
    with np.errstate(all="ignore"):  # huge shapes give inf, never a warning
        if kind == SPHERE:
            centre, radius = vector_at(rows, SPHERE_CENTER), rows[:, SPHERE_RADIUS]
            return centre[:, None, :] + radius[:, None, None] * e[None, :, :]
        if kind == CAPSULE:
            a, b = vector_at(rows, CAPSULE_A), vector_at(rows, CAPSULE_B)
            towards_b = ((b - a) @ e.T > 0.0)[:, :, None]  # (m, k, 1)
            end = np.where(towards_b, b[:, None, :], a[:, None, :])
            return end + rows[:, CAPSULE_RADIUS, None, None] * e[None, :, :]
        if kind == CYLINDER:
            centre, axis = vector_at(rows, CYLINDER_CENTER), vector_at(rows, CYLINDER_AXIS)
            radius = rows[:, CYLINDER_RADIUS]
            half = np.minimum(rows[:, CYLINDER_HALF_LENGTH], FAR_M)
            along = axis @ e.T  # (m, k)
            radial = e[None, :, :] - along[:, :, None] * axis[:, None, :]
            norm = np.linalg.norm(radial, axis=2)
            safe = np.where(norm > 1e-12, norm, 1.0)[:, :, None]
            rim = np.where((norm > 1e-12)[:, :, None], radial / safe, 0.0)
            ends = np.sign(along)[:, :, None] * (half[:, None, None] * axis[:, None, :])
            return centre[:, None, :] + ends + radius[:, None, None] * rim
        if kind == BOX:
            centre, half = vector_at(rows, BOX_CENTER), vector_at(rows, BOX_HALF)
            R = rows[:, BOX_ROTATION : BOX_ROTATION + 9].reshape(m, 3, 3)
            # box-frame signs of each direction: e @ R, (m, k, 3)
            signs = np.where(np.einsum("kj,mji->mki", e, R) >= 0.0, 1.0, -1.0)
            return centre[:, None, :] + np.einsum("mki,mji->mkj", signs * half[:, None, :], R)
        if kind == HALFSPACE:
            corners = _halfspace_corners(rows)  # (m, 8, 3)
            best = np.argmax(np.einsum("kj,mcj->mkc", e, corners), axis=2)  # (m, k)
            return np.take_along_axis(corners, best[:, :, None], axis=1)
    raise ValueError(f"unknown obstacle kind {kind}")


def support_points(kind: int, row: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(k, 3) points (m) of the obstacle farthest along each of ``directions`` (k, 3) (unit).

    Exact for every shape; infinite cylinders are cut at ``FAR_M`` along their axis and a
    half-space is the box of side 2 ``FAR_M`` behind its plane."""
    from quadfield.viz.checks import check_array, check_kind

    kind = check_kind("support_points", kind)
    row = check_array("support_points", "row", row, (ROW,))
    directions = check_array("support_points", "directions", directions, (None, 3))
    return support_points_of(kind, row[None, :], directions)[0]


def plane_directions(plane: str, n: int = N_DIRECTIONS) -> tuple[np.ndarray, np.ndarray]:
    """The ``n`` in-plane directions an outline is traced at: (e (n, 3) in the world, u (n, 2)
    in ``plane``'s coordinates), counter-clockwise from the plane's first axis (unit). Every
    ``N_DIRECTIONS // n``-th of the full set, so a coarser outline's vertices are among the
    full outline's."""
    if plane not in PLANES or n not in (1, 2, 4, 8, 16, 32, 64, 128, 256):
        from quadfield.errors import InputError

        raise InputError(
            "plane_directions", None, f"expected a plane of {sorted(PLANES)} and n a power of 2"
        )
    i, j = PLANES[plane]
    theta = np.linspace(0.0, 2.0 * math.pi, N_DIRECTIONS, endpoint=False)[:: N_DIRECTIONS // n]
    u = np.stack([np.cos(theta), np.sin(theta)], -1)
    e = np.zeros((len(theta), 3))
    e[:, i], e[:, j] = u[:, 0], u[:, 1]
    return e, u


def flat_outlines(
    kinds: np.ndarray, data: np.ndarray, plane: str, n: int = N_DIRECTIONS
) -> np.ndarray:
    """(m, n, 2) every obstacle's support points (m) at the ``n`` directions of
    ``plane_directions``, projected into ``plane``: the vertices of its outline (repeated
    where a corner holds several directions). ``kinds`` (m,), ``data`` (m, 16)."""
    kinds = np.asarray(kinds).reshape(-1)
    data = np.asarray(data, dtype=float).reshape(-1, ROW)
    e, _ = plane_directions(plane, n)
    flat = np.empty((len(kinds), len(e), 2))
    for kind in np.unique(kinds):
        of_kind = kinds == kind
        flat[of_kind] = support_points_of(int(kind), data[of_kind], e)[:, :, list(PLANES[plane])]
    return flat


def bounded_axes(polygons: np.ndarray) -> np.ndarray:
    """(m, 2) whether each of the outlines ``polygons`` (m, h, 2) (m) is finite and spans less
    than ``FAR_M / 2`` along each axis of its plane: a shape cut at ``FAR_M`` (infinite) or
    bigger than that must not set a view's limits along that axis."""
    with np.errstate(all="ignore"):
        span = polygons.max(axis=1) - polygons.min(axis=1)
        return np.all(np.isfinite(polygons), axis=1) & (span < 0.5 * FAR_M)


def dedupe(polygon: np.ndarray) -> np.ndarray:
    """``polygon`` (h, 2) (m) without the vertices that repeat their predecessor (a corner that
    holds several directions); one vertex when all of them coincide."""
    repeated = np.all(np.abs(polygon - np.roll(polygon, 1, axis=0)) <= 1e-12, axis=1)
    if repeated.all():  # a single point
        return polygon[:1]
    return polygon[~repeated]


def outline(
    kind: int, row: np.ndarray, plane: str, inflate_m: float = 0.0
) -> tuple[np.ndarray, bool]:
    """The obstacle's outline in ``plane`` grown by ``inflate_m`` (m): an (h, 2) convex polygon
    (m), counter-clockwise, and whether it is bounded (``bounded_axes`` on both axes: an
    infinite shape's outline should not set the view's limits)."""
    from quadfield.viz.checks import check_array, check_kind, check_plane, check_real

    kind = check_kind("outline", kind)
    row = check_array("outline", "row", row, (ROW,))
    plane = check_plane("outline", plane)
    inflate_m = check_real("outline", "inflate_m", inflate_m)
    flat = flat_outlines(np.array([kind]), row[None, :], plane)[0]
    _, u = plane_directions(plane)
    with np.errstate(all="ignore"):
        polygon = flat + inflate_m * u
    bounded = bool(bounded_axes(flat[None])[0].all())
    return dedupe(polygon), bounded
