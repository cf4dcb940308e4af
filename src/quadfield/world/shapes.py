"""Convex obstacle shapes as flat arrays: exact signed distance, ray casting, culling.

A world is ``kinds`` (n,) int64 and ``data`` (n, ROW) float64 with ``ROW = 16``, one row per
obstacle. Lengths are in metres; unused columns are zero. Row layouts by kind code (the column
offsets are named in ``quadfield.world.kinds``: ``SPHERE_CENTER``, ``BOX_ROTATION`` ...; read
and write rows through them, never through bare numbers):

- ``SPHERE = 0``: ``[cx, cy, cz, r]`` centre (m) and radius (m).
- ``CYLINDER = 1``: ``[cx, cy, cz, ax, ay, az, r, half_length]`` centre (m), unit axis, radius
  (m) and half length along the axis (m); ``half_length = inf`` for an infinite cylinder.
  Finite cylinders have flat end caps.
- ``BOX = 2``: ``[cx, cy, cz, hx, hy, hz, R00, R01, R02, R10, R11, R12, R20, R21, R22]`` centre
  (m), half extents along the box's own axes (m) and the rotation R from box frame to world,
  row-major (the columns of R are the box axes in world coordinates).
- ``HALFSPACE = 3``: ``[px, py, pz, nx, ny, nz]`` a point on the boundary plane (m) and the
  unit outward normal; the solid is the side opposite to n (a floor ``z <= 0`` has n = +z).
- ``CAPSULE = 4``: ``[ax, ay, az, bx, by, bz, r]`` the end points of the core segment (m) and
  the radius (m).

The compiled kernels take the whole world and an obstacle index, so loops over obstacles
create no array views and allocate nothing. ``distance_to``, ``ray_distance``,
``bounding_sphere``, ``nearest`` and ``cast_ray`` are inlined into their callers; the per-shape
kernels behind them are ordinary compiled calls that take the row by value (a 16-tuple, so no
array and no reference count crosses the call), which keeps the culling loops of ``nearest``
and ``cast_ray`` small and the compile time short. Directions are unit vectors, lengths in m.
Build rows with the ``row_for_*`` functions (they validate and normalise) and stack them with
``world_from_shapes``.

The builders keep every row inside the world's numeric domain (``world.domain``, design §9):
coordinates and sizes within ``WORLD_LIMIT_M``, sizes at least ``MIN_SIZE_M``. There the kernels'
error is about 6e-16 times the coordinates' magnitude (about 1e-9 m), measured against 60-digit
arithmetic; far beyond it squares overflow and an obstacle's distance becomes inf or NaN.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from numba import njit

from quadfield.world.domain import MAX_DIRECTION, MIN_DIRECTION, MIN_SIZE_M, WORLD_LIMIT_M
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
    KIND_NAMES,
    ROW,
    SPHERE,
    SPHERE_CENTER,
    SPHERE_RADIUS,
)

CULL_SLACK_M = 1e-9
"""Margin (m) added to bounding radii in the culling tests, so that rounding in the cheap
test never discards an obstacle that the exact test would keep."""

ROTATION_TOLERANCE = 1e-9
"""Largest accepted deviation of a box rotation from orthonormal with determinant +1."""

_PARALLEL_A = 1e-200
"""Squared sine (dimensionless) below which a ray counts as parallel to a cylinder axis."""


# ---------------------------------------------------------------------------------------------
# small vector helpers


@njit(cache=True, error_model="numpy")
def _unit_or(x: float, y: float, z: float, fx: float, fy: float, fz: float) -> tuple:
    """(x, y, z) scaled to unit length, or the fallback unit vector (fx, fy, fz) when zero.

    Tiny vectors are rescaled before squaring so the result stays unit to rounding."""
    norm = math.sqrt(x * x + y * y + z * z)
    if norm > 1e-150 and norm < 1e150:
        return x / norm, y / norm, z / norm
    scale = max(abs(x), abs(y), abs(z))
    if scale == 0.0 or not math.isfinite(scale):
        return fx, fy, fz
    x, y, z = x / scale, y / scale, z / scale
    norm = math.sqrt(x * x + y * y + z * z)
    return x / norm, y / norm, z / norm


@njit(cache=True, error_model="numpy")
def _perpendicular(ax: float, ay: float, az: float) -> tuple:
    """A unit vector perpendicular to (ax, ay, az), chosen deterministically (+x for a = +z).

    The world axis least aligned with a, with its component along a removed; +x for a = 0."""
    if abs(ax) <= abs(ay) and abs(ax) <= abs(az):
        ex, ey, ez = 1.0, 0.0, 0.0
    elif abs(ay) <= abs(az):
        ex, ey, ez = 0.0, 1.0, 0.0
    else:
        ex, ey, ez = 0.0, 0.0, 1.0
    a2 = ax * ax + ay * ay + az * az
    if a2 == 0.0:
        return 1.0, 0.0, 0.0
    k = (ex * ax + ey * ay + ez * az) / a2
    return _unit_or(ex - k * ax, ey - k * ay, ez - k * az, ex, ey, ez)


@njit(cache=True, error_model="numpy")
def _unit_or_perpendicular(x: float, y: float, z: float, ax: float, ay: float, az: float) -> tuple:
    """(x, y, z) scaled to unit length, or ``_perpendicular(a)`` when (x, y, z) is zero."""
    norm = math.sqrt(x * x + y * y + z * z)
    if norm > 1e-150 and norm < 1e150:
        return x / norm, y / norm, z / norm
    if x == 0.0 and y == 0.0 and z == 0.0:
        return _perpendicular(ax, ay, az)
    return _unit_or(x, y, z, 1.0, 0.0, 0.0)


# ---------------------------------------------------------------------------------------------
# signed distance


@njit(cache=True, error_model="numpy", inline="always")
def _row_of(data: np.ndarray, i: int) -> tuple:
    """Row ``i`` of ``data`` (n, 16) as a 16-tuple of floats: the per-shape kernels take it by
    value, so calling them passes no array (and counts no references)."""
    return (
        data[i, 0],
        data[i, 1],
        data[i, 2],
        data[i, 3],
        data[i, 4],
        data[i, 5],
        data[i, 6],
        data[i, 7],
        data[i, 8],
        data[i, 9],
        data[i, 10],
        data[i, 11],
        data[i, 12],
        data[i, 13],
        data[i, 14],
        data[i, 15],
    )


@njit(cache=True, error_model="numpy")
def _sphere_distance(row: tuple, px: float, py: float, pz: float) -> tuple:
    """Signed distance (m) and unit gradient for a SPHERE row (16-tuple); +x at the centre."""
    c = SPHERE_CENTER
    wx, wy, wz = px - row[c], py - row[c + 1], pz - row[c + 2]
    norm = math.sqrt(wx * wx + wy * wy + wz * wz)
    nx, ny, nz = _unit_or(wx, wy, wz, 1.0, 0.0, 0.0)
    return norm - row[SPHERE_RADIUS], nx, ny, nz


@njit(cache=True, error_model="numpy")
def _cylinder_distance(row: tuple, px: float, py: float, pz: float) -> tuple:
    """Signed distance (m) and unit gradient for a CYLINDER row (16-tuple), finite or not.

    In the meridian half-plane (radial distance rho, axial coordinate s) the solid is the
    rectangle rho <= r, |s| <= half_length, whose exact distance is that of the solid."""
    a, c = CYLINDER_AXIS, CYLINDER_CENTER
    ax, ay, az = row[a], row[a + 1], row[a + 2]
    radius, half_length = row[CYLINDER_RADIUS], row[CYLINDER_HALF_LENGTH]
    wx, wy, wz = px - row[c], py - row[c + 1], pz - row[c + 2]
    s = wx * ax + wy * ay + wz * az
    qx, qy, qz = wx - s * ax, wy - s * ay, wz - s * az
    rho = math.sqrt(qx * qx + qy * qy + qz * qz)
    d_radial = rho - radius
    d_axial = abs(s) - half_length
    sign = 1.0 if s >= 0.0 else -1.0
    if d_radial > 0.0 and d_axial > 0.0:  # beyond the rim: distance to the edge circle
        d = math.sqrt(d_radial * d_radial + d_axial * d_axial)
        kr = d_radial / rho
        ka = d_axial * sign
        nx, ny, nz = _unit_or(kr * qx + ka * ax, kr * qy + ka * ay, kr * qz + ka * az, ax, ay, az)
        return d, nx, ny, nz
    if d_radial >= d_axial:
        nx, ny, nz = _unit_or_perpendicular(qx, qy, qz, ax, ay, az)
        return d_radial, nx, ny, nz
    return d_axial, sign * ax, sign * ay, sign * az


@njit(cache=True, error_model="numpy", inline="always")
def _to_box_frame(row: tuple, x: float, y: float, z: float) -> tuple:
    """A world vector in the frame of a BOX row (16-tuple): R^T (x, y, z)."""
    r = BOX_ROTATION
    return (
        row[r] * x + row[r + 3] * y + row[r + 6] * z,
        row[r + 1] * x + row[r + 4] * y + row[r + 7] * z,
        row[r + 2] * x + row[r + 5] * y + row[r + 8] * z,
    )


@njit(cache=True, error_model="numpy", inline="always")
def _box_point(row: tuple, px: float, py: float, pz: float) -> tuple:
    """Box-frame coordinates (m) of the point p (m) relative to a BOX row's centre."""
    c = BOX_CENTER
    return _to_box_frame(row, px - row[c], py - row[c + 1], pz - row[c + 2])


@njit(cache=True, error_model="numpy")
def _box_distance(row: tuple, px: float, py: float, pz: float) -> tuple:
    """Exact signed distance (m) and unit gradient for a BOX row (16-tuple).

    Outside: distance to the box; inside: minus the distance to the nearest face (ties go to
    the first axis, a zero coordinate to the + face)."""
    h = BOX_HALF
    hx, hy, hz = row[h], row[h + 1], row[h + 2]
    qx, qy, qz = _box_point(row, px, py, pz)
    sx = 1.0 if qx >= 0.0 else -1.0
    sy = 1.0 if qy >= 0.0 else -1.0
    sz = 1.0 if qz >= 0.0 else -1.0
    ex, ey, ez = abs(qx) - hx, abs(qy) - hy, abs(qz) - hz
    if ex > 0.0 or ey > 0.0 or ez > 0.0:
        ox, oy, oz = max(ex, 0.0), max(ey, 0.0), max(ez, 0.0)
        d = math.sqrt(ox * ox + oy * oy + oz * oz)
        gx, gy, gz = _unit_or(sx * ox, sy * oy, sz * oz, sx, 0.0, 0.0)
    elif ex >= ey and ex >= ez:
        d, gx, gy, gz = ex, sx, 0.0, 0.0
    elif ey >= ez:
        d, gx, gy, gz = ey, 0.0, sy, 0.0
    else:
        d, gx, gy, gz = ez, 0.0, 0.0, sz
    r = BOX_ROTATION
    return (
        d,
        row[r] * gx + row[r + 1] * gy + row[r + 2] * gz,
        row[r + 3] * gx + row[r + 4] * gy + row[r + 5] * gz,
        row[r + 6] * gx + row[r + 7] * gy + row[r + 8] * gz,
    )


@njit(cache=True, error_model="numpy")
def _halfspace_distance(row: tuple, px: float, py: float, pz: float) -> tuple:
    """Signed distance (m) to the boundary plane of a HALFSPACE row (16-tuple) and its normal."""
    n, q = HALFSPACE_NORMAL, HALFSPACE_POINT
    nx, ny, nz = row[n], row[n + 1], row[n + 2]
    d = (px - row[q]) * nx + (py - row[q + 1]) * ny + (pz - row[q + 2]) * nz
    return d, nx, ny, nz


@njit(cache=True, error_model="numpy")
def _capsule_distance(row: tuple, px: float, py: float, pz: float) -> tuple:
    """Signed distance (m) and unit gradient for a CAPSULE row (16-tuple).

    On the core segment the gradient is a fixed perpendicular of the segment."""
    a, b = CAPSULE_A, CAPSULE_B
    ax, ay, az = row[a], row[a + 1], row[a + 2]
    ux, uy, uz = row[b] - ax, row[b + 1] - ay, row[b + 2] - az
    wx, wy, wz = px - ax, py - ay, pz - az
    length2 = ux * ux + uy * uy + uz * uz
    t = 0.0
    if length2 > 0.0:
        t = min(max((wx * ux + wy * uy + wz * uz) / length2, 0.0), 1.0)
    vx, vy, vz = wx - t * ux, wy - t * uy, wz - t * uz
    norm = math.sqrt(vx * vx + vy * vy + vz * vz)
    nx, ny, nz = _unit_or_perpendicular(vx, vy, vz, ux, uy, uz)
    return norm - row[CAPSULE_RADIUS], nx, ny, nz


@njit(cache=True, error_model="numpy", inline="always")
def distance_to(
    kinds: np.ndarray, data: np.ndarray, i: int, px: float, py: float, pz: float
) -> tuple:
    """Exact signed distance (m) from point p (m) to the surface of obstacle ``i``.

    Returns ``(d, nx, ny, nz)``: d is negative inside; (nx, ny, nz) is the unit gradient of the
    signed distance field: outside, the direction from the closest surface point to p; inside,
    outward (away from the nearest face). Where the gradient is undefined (sphere centre,
    cylinder axis, capsule core, medial points of a box) a fixed valid unit vector is returned.
    ``kinds`` (n,), ``data`` (n, 16); an unknown kind gives ``(nan, 1, 0, 0)``.
    """
    kind = kinds[i]
    row = _row_of(data, i)
    if kind == SPHERE:
        return _sphere_distance(row, px, py, pz)
    if kind == CYLINDER:
        return _cylinder_distance(row, px, py, pz)
    if kind == BOX:
        return _box_distance(row, px, py, pz)
    if kind == HALFSPACE:
        return _halfspace_distance(row, px, py, pz)
    if kind == CAPSULE:
        return _capsule_distance(row, px, py, pz)
    return math.nan, 1.0, 0.0, 0.0


# ---------------------------------------------------------------------------------------------
# ray casting


@njit(cache=True, error_model="numpy")
def _sphere_entry(
    cx: float,
    cy: float,
    cz: float,
    radius: float,
    ox: float,
    oy: float,
    oz: float,
    dx: float,
    dy: float,
    dz: float,
) -> float:
    """Smallest t >= 0 (m) where the ray o + t d (unit d) meets the sphere; 0 from inside.

    The discriminant is formed from the ray's closest approach to the centre and the root as
    c / (-b + sqrt(disc)), so neither a far origin nor a grazing ray cancels digits."""
    wx, wy, wz = ox - cx, oy - cy, oz - cz
    c = wx * wx + wy * wy + wz * wz - radius * radius
    if c <= 0.0:
        return 0.0
    b = wx * dx + wy * dy + wz * dz
    if b >= 0.0:
        return math.inf
    qx, qy, qz = wx - b * dx, wy - b * dy, wz - b * dz
    disc = radius * radius - (qx * qx + qy * qy + qz * qz)
    if disc < 0.0:
        return math.inf
    return c / (math.sqrt(disc) - b)


@njit(cache=True, error_model="numpy")
def _cylinder_ray(
    row: tuple,
    ox: float,
    oy: float,
    oz: float,
    dx: float,
    dy: float,
    dz: float,
) -> float:
    """Entry distance (m) of the ray into a CYLINDER row (16-tuple): the interval inside the
    infinite side surface (a quadratic) intersected with the slab between the caps."""
    a, c = CYLINDER_AXIS, CYLINDER_CENTER
    ax, ay, az = row[a], row[a + 1], row[a + 2]
    radius, half_length = row[CYLINDER_RADIUS], row[CYLINDER_HALF_LENGTH]
    wx, wy, wz = ox - row[c], oy - row[c + 1], oz - row[c + 2]
    s0 = wx * ax + wy * ay + wz * az
    sd = dx * ax + dy * ay + dz * az
    px, py, pz = wx - s0 * ax, wy - s0 * ay, wz - s0 * az  # radial part of the origin
    vx, vy, vz = dx - sd * ax, dy - sd * ay, dz - sd * az  # radial part of the direction
    c = px * px + py * py + pz * pz - radius * radius
    if c <= 0.0 and abs(s0) <= half_length:
        return 0.0
    # slab between the caps
    if sd == 0.0:
        if abs(s0) > half_length:
            return math.inf
        t_lo, t_hi = -math.inf, math.inf
    else:
        t1 = (-half_length - s0) / sd
        t2 = (half_length - s0) / sd
        t_lo, t_hi = min(t1, t2), max(t1, t2)
    # side: a t^2 + 2 b t + c = 0
    a = vx * vx + vy * vy + vz * vz
    b = px * vx + py * vy + pz * vz
    if a < _PARALLEL_A:
        if c > 0.0:
            return math.inf
    else:
        if c > 0.0 and b >= 0.0:
            return math.inf
        k = b / a
        qx, qy, qz = px - k * vx, py - k * vy, pz - k * vz
        disc = a * (radius * radius - (qx * qx + qy * qy + qz * qz))
        if disc < 0.0:
            return math.inf
        root = math.sqrt(disc)
        if b <= 0.0:
            q = root - b
            if q == 0.0:
                side_lo, side_hi = 0.0, 0.0
            else:
                side_lo, side_hi = c / q, q / a
        else:
            q = -b - root
            side_lo, side_hi = q / a, c / q
        t_lo = max(t_lo, side_lo)
        t_hi = min(t_hi, side_hi)
    if t_lo > t_hi or t_hi < 0.0:
        return math.inf
    return max(t_lo, 0.0)


@njit(cache=True, error_model="numpy")
def _slab(o: float, d: float, h: float, t_lo: float, t_hi: float) -> tuple:
    """The ray parameter interval (m) narrowed by the slab |o + t d| <= h (empty: lo > hi)."""
    if d == 0.0:
        if abs(o) > h:
            return math.inf, -math.inf
        return t_lo, t_hi
    t1 = (-h - o) / d
    t2 = (h - o) / d
    if t1 > t2:
        t1, t2 = t2, t1
    return max(t_lo, t1), min(t_hi, t2)


@njit(cache=True, error_model="numpy")
def _box_ray(
    row: tuple,
    ox: float,
    oy: float,
    oz: float,
    dx: float,
    dy: float,
    dz: float,
) -> float:
    """Entry distance (m) of the ray into a BOX row (16-tuple) by slabs in the box frame."""
    h = BOX_HALF
    hx, hy, hz = row[h], row[h + 1], row[h + 2]
    lox, loy, loz = _box_point(row, ox, oy, oz)
    if abs(lox) <= hx and abs(loy) <= hy and abs(loz) <= hz:
        return 0.0
    ldx, ldy, ldz = _to_box_frame(row, dx, dy, dz)
    t_lo, t_hi = _slab(lox, ldx, hx, -math.inf, math.inf)
    t_lo, t_hi = _slab(loy, ldy, hy, t_lo, t_hi)
    t_lo, t_hi = _slab(loz, ldz, hz, t_lo, t_hi)
    if t_lo > t_hi or t_hi < 0.0:
        return math.inf
    return max(t_lo, 0.0)


@njit(cache=True, error_model="numpy")
def _halfspace_ray(
    row: tuple,
    ox: float,
    oy: float,
    oz: float,
    dx: float,
    dy: float,
    dz: float,
) -> float:
    """Distance (m) along the ray to the boundary plane of a HALFSPACE row (16-tuple)."""
    n, q = HALFSPACE_NORMAL, HALFSPACE_POINT
    nx, ny, nz = row[n], row[n + 1], row[n + 2]
    height = (ox - row[q]) * nx + (oy - row[q + 1]) * ny + (oz - row[q + 2]) * nz
    if height <= 0.0:
        return 0.0
    closing = dx * nx + dy * ny + dz * nz
    if closing >= 0.0:
        return math.inf
    return height / -closing


@njit(cache=True, error_model="numpy")
def _capsule_ray(
    row: tuple,
    ox: float,
    oy: float,
    oz: float,
    dx: float,
    dy: float,
    dz: float,
) -> float:
    """Entry distance (m) of the ray into a CAPSULE row (16-tuple): the first of the side entry
    (when it lands between the end points) and the entries into the two end spheres."""
    a, b = CAPSULE_A, CAPSULE_B
    ax, ay, az = row[a], row[a + 1], row[a + 2]
    bx, by, bz = row[b], row[b + 1], row[b + 2]
    radius = row[CAPSULE_RADIUS]
    ux, uy, uz = bx - ax, by - ay, bz - az
    wx, wy, wz = ox - ax, oy - ay, oz - az
    length2 = ux * ux + uy * uy + uz * uz
    t = 0.0
    if length2 > 0.0:
        t = min(max((wx * ux + wy * uy + wz * uz) / length2, 0.0), 1.0)
    ex, ey, ez = wx - t * ux, wy - t * uy, wz - t * uz
    if ex * ex + ey * ey + ez * ez <= radius * radius:
        return 0.0
    best = min(
        _sphere_entry(ax, ay, az, radius, ox, oy, oz, dx, dy, dz),
        _sphere_entry(bx, by, bz, radius, ox, oy, oz, dx, dy, dz),
    )
    if length2 == 0.0:
        return best
    length = math.sqrt(length2)
    ux, uy, uz = ux / length, uy / length, uz / length
    s0 = wx * ux + wy * uy + wz * uz
    sd = dx * ux + dy * uy + dz * uz
    px, py, pz = wx - s0 * ux, wy - s0 * uy, wz - s0 * uz
    vx, vy, vz = dx - sd * ux, dy - sd * uy, dz - sd * uz
    c = px * px + py * py + pz * pz - radius * radius
    a = vx * vx + vy * vy + vz * vz
    b = px * vx + py * vy + pz * vz
    if c > 0.0 and b < 0.0 and a >= _PARALLEL_A:
        k = b / a
        qx, qy, qz = px - k * vx, py - k * vy, pz - k * vz
        disc = a * (radius * radius - (qx * qx + qy * qy + qz * qz))
        if disc >= 0.0:
            t_side = c / (math.sqrt(disc) - b)
            s = s0 + t_side * sd
            if 0.0 <= s <= length and t_side < best:
                best = t_side
    return best


@njit(cache=True, error_model="numpy", inline="always")
def ray_distance(
    kinds: np.ndarray,
    data: np.ndarray,
    i: int,
    ox: float,
    oy: float,
    oz: float,
    dx: float,
    dy: float,
    dz: float,
) -> float:
    """Distance t (m) along the ray o + t d to its first meeting with obstacle ``i``.

    ``d`` must be a unit vector; o is in m. Returns the smallest t >= 0 where the ray meets the
    surface from outside, ``inf`` if it misses, and ``0.0`` if o is inside or on the obstacle.
    Exact: quadratics for sphere, cylinder side and capsule, slabs for caps and boxes, the
    plane for a half-space. ``kinds`` (n,), ``data`` (n, 16); an unknown kind never hits.
    """
    kind = kinds[i]
    row = _row_of(data, i)
    if kind == SPHERE:
        c = SPHERE_CENTER
        return _sphere_entry(
            row[c], row[c + 1], row[c + 2], row[SPHERE_RADIUS], ox, oy, oz, dx, dy, dz
        )
    if kind == CYLINDER:
        return _cylinder_ray(row, ox, oy, oz, dx, dy, dz)
    if kind == BOX:
        return _box_ray(row, ox, oy, oz, dx, dy, dz)
    if kind == HALFSPACE:
        return _halfspace_ray(row, ox, oy, oz, dx, dy, dz)
    if kind == CAPSULE:
        return _capsule_ray(row, ox, oy, oz, dx, dy, dz)
    return math.inf


# ---------------------------------------------------------------------------------------------
# culling and queries over a world


@njit(cache=True, error_model="numpy", inline="always")
def bounding_sphere(kinds: np.ndarray, data: np.ndarray, i: int) -> tuple:
    """A sphere containing obstacle ``i``: ``(cx, cy, cz, radius)`` in m.

    The radius is ``inf`` for infinite cylinders and half-spaces (their centre is the row's
    centre or plane point). ``kinds`` (n,), ``data`` (n, 16)."""
    kind = kinds[i]
    if kind == SPHERE:
        c = SPHERE_CENTER
        return data[i, c], data[i, c + 1], data[i, c + 2], data[i, SPHERE_RADIUS]
    if kind == CYLINDER:
        c = CYLINDER_CENTER
        r, h = data[i, CYLINDER_RADIUS], data[i, CYLINDER_HALF_LENGTH]
        return data[i, c], data[i, c + 1], data[i, c + 2], math.sqrt(r * r + h * h)
    if kind == BOX:
        c, e = BOX_CENTER, BOX_HALF
        hx, hy, hz = data[i, e], data[i, e + 1], data[i, e + 2]
        return data[i, c], data[i, c + 1], data[i, c + 2], math.sqrt(hx * hx + hy * hy + hz * hz)
    if kind == CAPSULE:
        a, b = CAPSULE_A, CAPSULE_B
        ax, ay, az = data[i, a], data[i, a + 1], data[i, a + 2]
        ux, uy, uz = data[i, b] - ax, data[i, b + 1] - ay, data[i, b + 2] - az
        half = 0.5 * math.sqrt(ux * ux + uy * uy + uz * uz)
        return ax + 0.5 * ux, ay + 0.5 * uy, az + 0.5 * uz, half + data[i, CAPSULE_RADIUS]
    # a half-space (or an unknown kind): the plane point, unbounded
    c = HALFSPACE_POINT
    return data[i, c], data[i, c + 1], data[i, c + 2], math.inf


@njit(cache=True, error_model="numpy", inline="always")
def nearest(kinds: np.ndarray, data: np.ndarray, px: float, py: float, pz: float) -> tuple:
    """The obstacle nearest to p (m): ``(index, d, nx, ny, nz)`` with d the signed distance (m)
    and (nx, ny, nz) its unit gradient, as ``distance_to``.

    The minimum over all obstacles (the first index on ties); ``(-1, inf, 0, 0, 0)`` for an
    empty world. An obstacle is skipped without the exact test when the distance from p to its
    bounding sphere already reaches the best distance found (a lower bound of its distance).
    ``kinds`` (n,), ``data`` (n, 16).
    """
    best, best_d, bx, by, bz = -1, math.inf, 0.0, 0.0, 0.0
    for i in range(kinds.shape[0]):
        cx, cy, cz, radius = bounding_sphere(kinds, data, i)
        wx, wy, wz = px - cx, py - cy, pz - cz
        lower = math.sqrt(wx * wx + wy * wy + wz * wz) - radius - CULL_SLACK_M
        if lower >= best_d:
            continue
        d, nx, ny, nz = distance_to(kinds, data, i, px, py, pz)
        if d < best_d:
            best, best_d, bx, by, bz = i, d, nx, ny, nz
    return best, best_d, bx, by, bz


@njit(cache=True, error_model="numpy", inline="always")
def cast_ray(
    kinds: np.ndarray,
    data: np.ndarray,
    ox: float,
    oy: float,
    oz: float,
    dx: float,
    dy: float,
    dz: float,
    max_range: float,
) -> tuple:
    """The first obstacle hit by the ray o + t d (unit d, o in m) within ``max_range`` (m).

    Returns ``(t, index)``: the smallest ``ray_distance`` over obstacles with t <= max_range
    (the first index on ties), or ``(inf, -1)``. An obstacle is skipped without the exact test
    when its bounding sphere lies behind the origin, off the ray's line, or wholly beyond the
    best hit so far (or max_range). ``kinds`` (n,), ``data`` (n, 16).
    """
    best_t, best_i = math.inf, -1
    for i in range(kinds.shape[0]):
        limit = min(best_t, max_range)
        cx, cy, cz, radius = bounding_sphere(kinds, data, i)
        radius += CULL_SLACK_M
        wx, wy, wz = cx - ox, cy - oy, cz - oz
        along = wx * dx + wy * dy + wz * dz
        if along < -radius or along - radius > limit:
            continue
        qx, qy, qz = wx - along * dx, wy - along * dy, wz - along * dz
        if qx * qx + qy * qy + qz * qz > radius * radius:
            continue
        t = ray_distance(kinds, data, i, ox, oy, oz, dx, dy, dz)
        if t < best_t and t <= max_range:
            best_t, best_i = t, i
    return best_t, best_i


# ---------------------------------------------------------------------------------------------
# builders (plain Python)


def _vector3(
    name: str, value: Sequence[float] | np.ndarray, limit: float = WORLD_LIMIT_M
) -> np.ndarray:
    """``value`` as a finite float64 array of shape (3,) with every component within
    +-``limit`` (the world's domain, ``world.domain``), or ValueError naming ``name``."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,):
        raise ValueError(f"{name} must have shape (3,), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if np.any(np.abs(arr) > limit):
        raise ValueError(
            f"{name} must lie within +-{limit:g} (the world's limit), got {arr.tolist()}"
        )
    return arr


def _positive(name: str, value: float, allow_inf: bool = False, floor: float = MIN_SIZE_M) -> float:
    """``value`` as a float in [floor, WORLD_LIMIT_M] (or ``inf`` when ``allow_inf``), or
    ValueError naming ``name``."""
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if math.isnan(number):
        raise ValueError(f"{name} must not be NaN")
    if math.isinf(number) and not (allow_inf and number > 0.0):
        raise ValueError(f"{name} must be finite, got {number}")
    if number <= 0.0:
        raise ValueError(f"{name} must be positive, got {number}")
    if number < floor:
        raise ValueError(f"{name} must be at least {floor:g} m, got {number:g}")
    if math.isfinite(number) and number > WORLD_LIMIT_M:
        raise ValueError(
            f"{name} must be at most {WORLD_LIMIT_M:g} m (the world's limit), got {number:g}"
        )
    return number


def _unit3(name: str, value: Sequence[float] | np.ndarray) -> np.ndarray:
    """``value`` (3,) normalised to unit length; ValueError for a vector whose length is not in
    [MIN_DIRECTION, MAX_DIRECTION] or that is not finite."""
    arr = _vector3(name, value, MAX_DIRECTION)
    scale = float(np.max(np.abs(arr)))
    if scale == 0.0:
        raise ValueError(f"{name} must be a non-zero vector")
    arr = arr / scale
    norm = scale * math.sqrt(float(arr @ arr))
    if not MIN_DIRECTION <= norm <= MAX_DIRECTION:
        raise ValueError(
            f"{name} must have a length in [{MIN_DIRECTION:g}, {MAX_DIRECTION:g}], got {norm:.3g}"
        )
    return arr / math.sqrt(float(arr @ arr))


def row_for_sphere(center: Sequence[float] | np.ndarray, radius: float) -> tuple[int, np.ndarray]:
    """``(SPHERE, row (16,))`` for a sphere of centre (3,) (m) and radius (m) > 0."""
    row = np.zeros(ROW)
    row[SPHERE_CENTER : SPHERE_CENTER + 3] = _vector3("sphere center", center)
    row[SPHERE_RADIUS] = _positive("sphere radius", radius)
    return SPHERE, row


def row_for_cylinder(
    center: Sequence[float] | np.ndarray,
    axis: Sequence[float] | np.ndarray,
    radius: float,
    half_length: float = math.inf,
) -> tuple[int, np.ndarray]:
    """``(CYLINDER, row (16,))`` for a cylinder of centre (3,) (m), axis direction (3,)
    (normalised here; must be non-zero), radius (m) > 0 and half length (m) > 0 along the axis
    (``inf``, the default, for an infinite cylinder)."""
    row = np.zeros(ROW)
    row[CYLINDER_CENTER : CYLINDER_CENTER + 3] = _vector3("cylinder center", center)
    row[CYLINDER_AXIS : CYLINDER_AXIS + 3] = _unit3("cylinder axis", axis)
    row[CYLINDER_RADIUS] = _positive("cylinder radius", radius)
    row[CYLINDER_HALF_LENGTH] = _positive(
        "cylinder half_length", half_length, allow_inf=True, floor=0.5 * MIN_SIZE_M
    )
    return CYLINDER, row


def row_for_box(
    center: Sequence[float] | np.ndarray,
    half_extents: Sequence[float] | np.ndarray,
    rotation: Sequence[Sequence[float]] | np.ndarray | None = None,
) -> tuple[int, np.ndarray]:
    """``(BOX, row (16,))`` for a box of centre (3,) (m), half extents (3,) (m) > 0 along its own
    axes and rotation (3, 3) from box frame to world (identity when None).

    The rotation must be orthonormal with determinant +1 to ``ROTATION_TOLERANCE``; it is stored
    projected onto the nearest rotation so the kernels see an orthonormal matrix."""
    extents = _vector3("box half_extents", half_extents)
    if np.any(extents <= 0.0):
        raise ValueError(f"box half_extents must all be positive, got {extents.tolist()}")
    if np.any(extents < 0.5 * MIN_SIZE_M):
        raise ValueError(
            f"box half_extents must all be at least {0.5 * MIN_SIZE_M:g} m, got {extents.tolist()}"
        )
    if rotation is None:
        matrix = np.eye(3)
    else:
        matrix = np.asarray(rotation, dtype=np.float64)
        if matrix.shape != (3, 3):
            raise ValueError(f"box rotation must have shape (3, 3), got shape {matrix.shape}")
        if not np.all(np.isfinite(matrix)):
            raise ValueError("box rotation must be finite")
        error = float(np.max(np.abs(matrix.T @ matrix - np.eye(3))))
        if error > ROTATION_TOLERANCE:
            raise ValueError(
                f"box rotation must be orthonormal (max |R^T R - I| = {error:.3g} > "
                f"{ROTATION_TOLERANCE:g})"
            )
        det = float(np.linalg.det(matrix))
        if abs(det - 1.0) > ROTATION_TOLERANCE:
            raise ValueError(f"box rotation must have determinant +1, got {det:.12g}")
        if error > 0.0:
            u, _, vt = np.linalg.svd(matrix)
            matrix = u @ vt
    row = np.zeros(ROW)
    row[BOX_CENTER : BOX_CENTER + 3] = _vector3("box center", center)
    row[BOX_HALF : BOX_HALF + 3] = extents
    row[BOX_ROTATION : BOX_ROTATION + 9] = matrix.reshape(9)
    return BOX, row


def row_for_halfspace(
    point: Sequence[float] | np.ndarray, normal: Sequence[float] | np.ndarray
) -> tuple[int, np.ndarray]:
    """``(HALFSPACE, row (16,))`` for the solid behind the plane through ``point`` (3,) (m) with
    outward ``normal`` (3,) (normalised here; must be non-zero)."""
    row = np.zeros(ROW)
    row[HALFSPACE_POINT : HALFSPACE_POINT + 3] = _vector3("halfspace point", point)
    row[HALFSPACE_NORMAL : HALFSPACE_NORMAL + 3] = _unit3("halfspace normal", normal)
    return HALFSPACE, row


def row_for_capsule(
    a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray, radius: float
) -> tuple[int, np.ndarray]:
    """``(CAPSULE, row (16,))`` for the points within ``radius`` (m) > 0 of the segment from
    ``a`` (3,) to ``b`` (3,) (m); a == b gives a sphere."""
    row = np.zeros(ROW)
    row[CAPSULE_A : CAPSULE_A + 3] = _vector3("capsule a", a)
    row[CAPSULE_B : CAPSULE_B + 3] = _vector3("capsule b", b)
    row[CAPSULE_RADIUS] = _positive("capsule radius", radius)
    return CAPSULE, row


def world_from_shapes(shapes: Iterable[tuple[int, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Stack ``(kind, row)`` pairs from the builders into a world ``(kinds (n,), data (n, 16))``.

    Raises ValueError for an unknown kind or a row that is not 16 numbers."""
    pairs = list(shapes)
    kinds = np.zeros(len(pairs), dtype=np.int64)
    data = np.zeros((len(pairs), ROW))
    for i, (kind, row) in enumerate(pairs):
        if int(kind) not in KIND_NAMES:
            raise ValueError(f"shape {i}: unknown kind {kind!r}")
        values = np.asarray(row, dtype=np.float64)
        if values.shape != (ROW,):
            raise ValueError(f"shape {i}: row must have shape ({ROW},), got {values.shape}")
        kinds[i] = int(kind)
        data[i] = values
    return kinds, data
