"""Seeded world generators: obstacle fields with a collision-free start and goal.

Every generator returns a :class:`World`: obstacle dicts in the scenario format (SI units: m,
rad), a start and a goal (m) and the parameters that made it. The same seed gives the same
world; randomness comes only from ``numpy.random.default_rng(seed)``.

Start and goal are guaranteed to lie outside every obstacle inflated by ``clearance_m``
(default 1.0 m: the vehicle's 0.5 m bounding sphere plus a 0.5 m margin; up to 1e-9 m of
rounding): the generators remove or redraw obstacles to make it so, or refuse the parameters
with an ``InputError`` (a ``ValueError``) when they cannot.

Obstacle dicts produced here::

    {"type": "sphere", "center_m": [x, y, z], "radius_m": r}
    {"type": "cylinder", "center_m": [x, y], "radius_m": r}        # infinite, vertical
    {"type": "box", "center_m": [x, y, z], "size_m": [sx, sy, sz], "yaw_rad": psi}

The generators:

- ``poisson_forest``: vertical cylinders at the points of a homogeneous Poisson process (after
  Karaman and Frazzoli, "High-speed flight in an ergodic forest", ICRA 2012).
- ``random_spheres``: a fixed number of spheres, uniform in a box.
- ``concave_trap``: a U of three boxes around the start, open away from the goal; a plain
  potential field stops in front of its bottom.
- ``narrow_passage``: a wall of two boxes with a gap between start and goal.
- ``goal_near_obstacle``: the goal within the repulsion's reach of an obstacle, so that
  repulsion and attraction balance before the goal.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import operator
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from quadfield.errors import InputError

DEFAULT_CLEARANCE_M = 1.0
"""Default clearance of start and goal (m): 0.5 m bounding sphere plus a 0.5 m margin."""
DEFAULT_ALTITUDE_M = 7.0
"""Default flight altitude of start and goal (m), the report's."""
MAX_OBSTACLES = 100_000
"""Largest (expected) number of obstacles a generator accepts."""
CLEARANCE_TOLERANCE_M = 1e-9
"""Rounding allowed in the clearance guarantee (m): a start placed exactly ``clearance_m`` from
a surface may compute a hair closer."""
MAX_REDRAWS = 1000
"""Draws allowed per sphere in ``random_spheres`` before the parameters are refused."""

Vec3 = tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class World:
    """A generated world: obstacles in the scenario format, start and goal (m), provenance.

    ``obstacles`` are dicts as in a scenario's ``[[obstacles]]`` tables (SI units);
    ``start_m`` and ``goal_m`` are (3,) positions (m); ``seed`` and ``params`` are what the
    generator was called with (after checking), enough to make the same world again.
    """

    name: str
    description: str
    obstacles: list[dict[str, Any]]
    start_m: Vec3
    goal_m: Vec3
    seed: int
    params: dict[str, Any]


# --- parameter checks ------------------------------------------------------------------------


def _where(generator: str) -> str:
    return f"generator '{generator}'"


def _number(
    generator: str,
    key: str,
    value: Any,
    *,
    low: float | None = None,
    low_open: bool = False,
    high: float | None = None,
    high_open: bool = False,
) -> float:
    """``value`` as a finite float within the bounds, else an InputError naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(_where(generator), key, f"expected a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise InputError(_where(generator), key, f"{x} is not finite")
    if low is not None and (x <= low if low_open else x < low):
        relation = "greater than" if low_open else "at least"
        raise InputError(_where(generator), key, f"{x} must be {relation} {low}")
    if high is not None and (x >= high if high_open else x > high):
        relation = "less than" if high_open else "at most"
        raise InputError(_where(generator), key, f"{x} must be {relation} {high}")
    return x


def _integer(generator: str, key: str, value: Any, *, low: int, high: int) -> int:
    """``value`` as an int in [low, high], else an InputError naming ``key``."""
    if isinstance(value, bool):
        raise InputError(_where(generator), key, f"expected an integer, got {value!r}")
    try:
        n = operator.index(value)
    except TypeError:
        raise InputError(_where(generator), key, f"expected an integer, got {value!r}") from None
    if not low <= n <= high:
        raise InputError(_where(generator), key, f"{n} must be within [{low}, {high}]")
    return n


def _seed(generator: str, seed: Any) -> int:
    return _integer(generator, "seed", seed, low=0, high=2**63 - 1)


def _pair(generator: str, key: str, value: Any) -> tuple[Any, Any]:
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != 2:
        raise InputError(_where(generator), key, f"expected a pair (low, high), got {value!r}")
    return value[0], value[1]


def _radius_range(generator: str, key: str, value: Any) -> tuple[float, float]:
    """A radius range (m): 0 < low <= high."""
    lo, hi = _pair(generator, key, value)
    lo = _number(generator, f"{key}[0]", lo, low=0.0, low_open=True)
    hi = _number(generator, f"{key}[1]", hi, low=0.0, low_open=True)
    if lo > hi:
        raise InputError(
            _where(generator), key, f"reversed: low {lo} m is greater than high {hi} m"
        )
    return lo, hi


def _region(generator: str, key: str, value: Any, dims: int) -> tuple[tuple[float, float], ...]:
    """A box region ``((xmin, xmax), ...)`` (m) of ``dims`` axes, each with min < max."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != dims:
        raise InputError(
            _where(generator), key, f"expected {dims} (min, max) pairs (m), got {value!r}"
        )
    out = []
    for i, axis in enumerate(value):
        lo, hi = _pair(generator, f"{key}[{i}]", axis)
        lo = _number(generator, f"{key}[{i}][0]", lo)
        hi = _number(generator, f"{key}[{i}][1]", hi)
        if not lo < hi:
            raise InputError(
                _where(generator), f"{key}[{i}]", f"empty: min {lo} m is not less than max {hi} m"
            )
        out.append((lo, hi))
    return tuple(out)


def _point(generator: str, key: str, value: Any) -> Vec3:
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != 3:
        raise InputError(_where(generator), key, f"expected [x, y, z] (m), got {value!r}")
    x, y, z = (_number(generator, f"{key}[{i}]", v) for i, v in enumerate(value))
    return (x, y, z)


def _heading(generator: str, heading_rad: Any, rng: np.random.Generator) -> float:
    """The heading (rad): as given, or drawn uniformly in [-pi, pi) when None."""
    if heading_rad is None:
        return float(rng.uniform(-math.pi, math.pi))
    return _number(generator, "heading_rad", heading_rad, low=-100.0, high=100.0)


# --- geometry --------------------------------------------------------------------------------


def _signed_distance(obstacle: dict[str, Any], p: np.ndarray) -> float:
    """Signed distance (m) from the point ``p`` (3,) to the surface of a generated obstacle."""
    kind = obstacle["type"]
    c = np.asarray(obstacle["center_m"], dtype=float)
    if kind == "sphere":
        return float(np.linalg.norm(p - c) - obstacle["radius_m"])
    if kind == "cylinder":  # infinite, vertical (the only cylinder generated here)
        return float(np.hypot(p[0] - c[0], p[1] - c[1]) - obstacle["radius_m"])
    if kind == "box":
        cy, sy = math.cos(obstacle["yaw_rad"]), math.sin(obstacle["yaw_rad"])
        d = p - c
        local = np.array([cy * d[0] + sy * d[1], -sy * d[0] + cy * d[1], d[2]])
        q = np.abs(local) - 0.5 * np.asarray(obstacle["size_m"], dtype=float)
        return float(np.linalg.norm(np.maximum(q, 0.0)) + min(float(q.max()), 0.0))
    raise ValueError(f"unknown obstacle type {kind!r}")


def _check_clear(
    generator: str, obstacles: list[dict[str, Any]], start: Vec3, goal: Vec3, clearance: float
) -> None:
    """InputError unless every coordinate is finite and start and goal are at least
    ``clearance`` (m) from every obstacle (to ``CLEARANCE_TOLERANCE_M``)."""
    numbers = [*start, *goal]
    for obstacle in obstacles:
        for value in obstacle.values():
            if isinstance(value, list):
                numbers += value
            elif isinstance(value, float):
                numbers.append(value)
    if not all(math.isfinite(v) for v in numbers):
        raise InputError(
            _where(generator), None, "these parameters give coordinates that are not finite"
        )
    for label, point in (("start", start), ("goal", goal)):
        p = np.asarray(point)
        for i, obstacle in enumerate(obstacles):
            d = _signed_distance(obstacle, p)
            if not d >= clearance - CLEARANCE_TOLERANCE_M:
                raise InputError(
                    _where(generator),
                    None,
                    f"these parameters put the {label} {_fmt(point)} m {d:.6g} m from the "
                    f"surface of obstacle {i} ({obstacle['type']}), less than clearance_m = "
                    f"{clearance} m",
                )


def _fmt(point: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:.3g}" for v in point) + ")"


def _local_to_world(origin: Vec3, heading: float, u: float, v: float, w: float = 0.0) -> Vec3:
    """World point (m) of local coordinates (u ahead along the heading, v to the left, w up)."""
    ch, sh = math.cos(heading), math.sin(heading)
    return (
        origin[0] + ch * u - sh * v,
        origin[1] + sh * u + ch * v,
        origin[2] + w,
    )


def _box(
    origin: Vec3,
    heading: float,
    center: tuple[float, float],
    size: tuple[float, float],
    height: float,
) -> dict[str, Any]:
    """A box dict centred at local (u, v) = ``center`` (m) with local sizes ``size`` (m) along
    u and v, ``height`` (m) tall, centred on the origin's altitude, yawed by the heading (rad)."""
    world_center = _local_to_world(origin, heading, center[0], center[1])
    return {
        "type": "box",
        "center_m": [float(c) for c in world_center],
        "size_m": [float(size[0]), float(size[1]), float(height)],
        "yaw_rad": float(heading),
    }


def _vec(point: Sequence[float]) -> Vec3:
    return (float(point[0]), float(point[1]), float(point[2]))


# --- generators ------------------------------------------------------------------------------


def poisson_forest(
    seed: int,
    *,
    density_per_m2: float = 0.1,
    radius_range_m: tuple[float, float] = (0.2, 0.6),
    region_m: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 20.0), (0.0, 20.0)),
    clearance_m: float = DEFAULT_CLEARANCE_M,
    standoff_m: float = 1.0,
    altitude_m: float = DEFAULT_ALTITUDE_M,
) -> World:
    """A forest of infinite vertical cylinders at the points of a homogeneous Poisson process.

    The number of trees is Poisson(``density_per_m2`` (1/m^2) times the region's area (m^2)),
    their axes uniform over ``region_m`` ((xmin, xmax), (ymin, ymax)) (m), their radii uniform
    in ``radius_range_m`` (m). Start and goal lie at mid-y and ``altitude_m`` (m), ``standoff_m``
    (m) outside the region's x-sides (start before xmin, goal after xmax); trees whose surface
    comes within ``clearance_m`` (m) of either are removed. ``params`` records ``n_sampled``
    (the Poisson count) and ``n_removed``.
    """
    g = "poisson_forest"
    seed = _seed(g, seed)
    density = _number(g, "density_per_m2", density_per_m2, low=0.0)
    r_lo, r_hi = _radius_range(g, "radius_range_m", radius_range_m)
    (x0, x1), (y0, y1) = _region(g, "region_m", region_m, 2)
    clearance = _number(g, "clearance_m", clearance_m, low=0.0)
    standoff = _number(g, "standoff_m", standoff_m, low=0.0)
    altitude = _number(g, "altitude_m", altitude_m)
    area = (x1 - x0) * (y1 - y0)
    expected = density * area
    if not expected <= MAX_OBSTACLES:
        raise InputError(
            _where(g),
            "density_per_m2",
            f"{density} /m^2 over {area:.6g} m^2 expects {expected:.6g} trees, "
            f"more than {MAX_OBSTACLES}",
        )
    rng = np.random.default_rng(seed)
    n = int(rng.poisson(expected))
    xy = rng.uniform((x0, y0), (x1, y1), size=(n, 2))
    radii = rng.uniform(r_lo, r_hi, size=n)
    y_mid = 0.5 * (y0 + y1)
    start = (x0 - standoff, y_mid, altitude)
    goal = (x1 + standoff, y_mid, altitude)
    keep = np.ones(n, dtype=bool)
    for point in (start, goal):
        gap = np.hypot(xy[:, 0] - point[0], xy[:, 1] - point[1]) - radii
        keep &= gap >= clearance
    obstacles = [
        {"type": "cylinder", "center_m": [float(x), float(y)], "radius_m": float(r)}
        for (x, y), r in zip(xy[keep], radii[keep], strict=True)
    ]
    _check_clear(g, obstacles, start, goal, clearance)
    params = {
        "density_per_m2": density,
        "radius_range_m": (r_lo, r_hi),
        "region_m": ((x0, x1), (y0, y1)),
        "clearance_m": clearance,
        "standoff_m": standoff,
        "altitude_m": altitude,
        "n_sampled": n,
        "n_removed": int(n - keep.sum()),
    }
    return World(
        name=g,
        description=(
            f"Poisson forest, seed {seed}: {len(obstacles)} vertical cylinders "
            f"(density {density:g} /m^2, radii {r_lo:g}-{r_hi:g} m) over "
            f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m"
        ),
        obstacles=obstacles,
        start_m=start,
        goal_m=goal,
        seed=seed,
        params=params,
    )


def random_spheres(
    seed: int,
    *,
    count: int = 20,
    radius_range_m: tuple[float, float] = (0.3, 1.0),
    region_m: tuple[tuple[float, float], ...] = ((0.0, 20.0), (0.0, 20.0), (2.0, 12.0)),
    clearance_m: float = DEFAULT_CLEARANCE_M,
) -> World:
    """``count`` spheres with centres uniform in ``region_m`` ((xmin, xmax), (ymin, ymax),
    (zmin, zmax)) (m) and radii uniform in ``radius_range_m`` (m).

    Start and goal are the region's opposite corners (xmin, ymin) and (xmax, ymax) at mid-height
    (m). A sphere whose surface comes within ``clearance_m`` (m) of either is drawn again, so the
    count stays exact; parameters where that keeps failing are refused.
    """
    g = "random_spheres"
    seed = _seed(g, seed)
    count = _integer(g, "count", count, low=0, high=MAX_OBSTACLES)
    r_lo, r_hi = _radius_range(g, "radius_range_m", radius_range_m)
    region = _region(g, "region_m", region_m, 3)
    clearance = _number(g, "clearance_m", clearance_m, low=0.0)
    (x0, x1), (y0, y1), (z0, z1) = region
    z_mid = 0.5 * (z0 + z1)
    start = (x0, y0, z_mid)
    goal = (x1, y1, z_mid)
    ends = np.array([start, goal])
    lows, highs = np.array([x0, y0, z0]), np.array([x1, y1, z1])
    rng = np.random.default_rng(seed)
    obstacles = []
    for i in range(count):
        for _ in range(MAX_REDRAWS):
            center = rng.uniform(lows, highs)
            radius = float(rng.uniform(r_lo, r_hi))
            if np.all(np.linalg.norm(ends - center, axis=1) - radius >= clearance):
                break
        else:
            raise InputError(
                _where(g),
                None,
                f"sphere {i}: no place found in {MAX_REDRAWS} draws that keeps start and goal "
                f"{clearance} m clear; enlarge region_m or lower radius_range_m or clearance_m",
            )
        obstacles.append(
            {"type": "sphere", "center_m": [float(c) for c in center], "radius_m": radius}
        )
    _check_clear(g, obstacles, start, goal, clearance)
    params = {
        "count": count,
        "radius_range_m": (r_lo, r_hi),
        "region_m": region,
        "clearance_m": clearance,
    }
    return World(
        name=g,
        description=(
            f"Random spheres, seed {seed}: {count} spheres (radii {r_lo:g}-{r_hi:g} m) in "
            f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] x [{z0:g}, {z1:g}] m"
        ),
        obstacles=obstacles,
        start_m=start,
        goal_m=goal,
        seed=seed,
        params=params,
    )


def concave_trap(
    seed: int = 0,
    *,
    width_m: float = 4.0,
    depth_m: float = 3.0,
    thickness_m: float = 0.4,
    height_m: float = 10.0,
    goal_distance_m: float = 3.0,
    start_m: Sequence[float] = (0.0, 0.0, DEFAULT_ALTITUDE_M),
    heading_rad: float | None = 0.0,
    clearance_m: float = DEFAULT_CLEARANCE_M,
) -> World:
    """A U of three boxes around the start, open away from the goal: a local-minimum trap.

    In the frame of the heading ``heading_rad`` (rad) from ``start_m`` (m): the pocket is
    ``width_m`` (m) wide between the arms and ``depth_m`` (m) deep from the mouth to the
    bottom's inner face, walls ``thickness_m`` (m) thick and ``height_m`` (m) tall (centred on
    the start's altitude). The start is at the pocket's centre, the goal ``goal_distance_m`` (m)
    behind the bottom's outer face, so the straight segment start-goal crosses the bottom and
    the field's attraction pins the vehicle against it. ``heading_rad=None`` draws the heading
    from ``seed``; otherwise the world does not depend on the seed.
    """
    g = "concave_trap"
    seed = _seed(g, seed)
    w = _number(g, "width_m", width_m, low=0.0, low_open=True)
    depth = _number(g, "depth_m", depth_m, low=0.0, low_open=True)
    t = _number(g, "thickness_m", thickness_m, low=0.0, low_open=True)
    h = _number(g, "height_m", height_m, low=0.0, low_open=True)
    behind = _number(g, "goal_distance_m", goal_distance_m, low=0.0, low_open=True)
    origin = _point(g, "start_m", start_m)
    clearance = _number(g, "clearance_m", clearance_m, low=0.0)
    rng = np.random.default_rng(seed)
    heading = _heading(g, heading_rad, rng)
    bottom = 0.5 * depth  # the bottom's inner face; the mouth is at -bottom
    arm_v = 0.5 * (w + t)
    obstacles = [
        _box(origin, heading, (bottom + 0.5 * t, 0.0), (t, w + 2.0 * t), h),  # bottom
        _box(origin, heading, (0.0, arm_v), (depth, t), h),  # left arm
        _box(origin, heading, (0.0, -arm_v), (depth, t), h),  # right arm
    ]
    start = origin
    goal = _local_to_world(origin, heading, bottom + t + behind, 0.0)
    _check_clear(g, obstacles, start, goal, clearance)
    params = {
        "width_m": w,
        "depth_m": depth,
        "thickness_m": t,
        "height_m": h,
        "goal_distance_m": behind,
        "start_m": origin,
        "heading_rad": heading,
        "clearance_m": clearance,
    }
    return World(
        name=g,
        description=(
            f"Concave trap: a U {w:g} m wide and {depth:g} m deep (walls {t:g} m) around the "
            f"start, open away from the goal {behind:g} m behind its bottom"
        ),
        obstacles=obstacles,
        start_m=start,
        goal_m=_vec(goal),
        seed=seed,
        params=params,
    )


def narrow_passage(
    seed: int = 0,
    *,
    gap_m: float = 1.4,
    wall_length_m: float = 10.0,
    thickness_m: float = 0.4,
    height_m: float = 10.0,
    gap_offset_m: float = 0.0,
    wall_distance_m: float = 5.0,
    goal_distance_m: float = 5.0,
    start_m: Sequence[float] = (0.0, 0.0, DEFAULT_ALTITUDE_M),
    heading_rad: float | None = 0.0,
    clearance_m: float = DEFAULT_CLEARANCE_M,
) -> World:
    """A wall across the way from start to goal, two boxes with a gap of ``gap_m`` (m).

    In the frame of the heading ``heading_rad`` (rad) from ``start_m`` (m): the wall's
    mid-plane is ``wall_distance_m`` (m) ahead of the start, perpendicular to the heading,
    ``wall_length_m`` (m) long in all (gap included, centred on the start-goal line),
    ``thickness_m`` (m) thick and ``height_m`` (m) tall; the gap's centre is ``gap_offset_m``
    (m) to the left of the line. The goal is ``goal_distance_m`` (m) beyond the wall's
    mid-plane. ``heading_rad=None`` draws the heading from ``seed``; otherwise the world does
    not depend on the seed.
    """
    g = "narrow_passage"
    seed = _seed(g, seed)
    gap = _number(g, "gap_m", gap_m, low=0.0, low_open=True)
    length = _number(g, "wall_length_m", wall_length_m, low=0.0, low_open=True)
    t = _number(g, "thickness_m", thickness_m, low=0.0, low_open=True)
    h = _number(g, "height_m", height_m, low=0.0, low_open=True)
    offset = _number(g, "gap_offset_m", gap_offset_m)
    ahead = _number(g, "wall_distance_m", wall_distance_m, low=0.0, low_open=True)
    beyond = _number(g, "goal_distance_m", goal_distance_m, low=0.0, low_open=True)
    origin = _point(g, "start_m", start_m)
    clearance = _number(g, "clearance_m", clearance_m, low=0.0)
    lo_edge, hi_edge = offset - 0.5 * gap, offset + 0.5 * gap
    if not (-0.5 * length < lo_edge and hi_edge < 0.5 * length):
        raise InputError(
            _where(g),
            "gap_m",
            f"a gap of {gap} m at offset {offset} m does not fit inside a wall of "
            f"{length} m: both wall segments need a positive length",
        )
    rng = np.random.default_rng(seed)
    heading = _heading(g, heading_rad, rng)
    end = 0.5 * length
    obstacles = [
        _box(origin, heading, (ahead, 0.5 * (hi_edge + end)), (t, end - hi_edge), h),  # left
        _box(origin, heading, (ahead, 0.5 * (lo_edge - end)), (t, lo_edge + end), h),  # right
    ]
    start = origin
    goal = _local_to_world(origin, heading, ahead + beyond, 0.0)
    _check_clear(g, obstacles, start, goal, clearance)
    params = {
        "gap_m": gap,
        "wall_length_m": length,
        "thickness_m": t,
        "height_m": h,
        "gap_offset_m": offset,
        "wall_distance_m": ahead,
        "goal_distance_m": beyond,
        "start_m": origin,
        "heading_rad": heading,
        "clearance_m": clearance,
    }
    return World(
        name=g,
        description=(
            f"Narrow passage: a {length:g} m wall ({t:g} m thick) with a {gap:g} m gap "
            f"between start and goal"
        ),
        obstacles=obstacles,
        start_m=start,
        goal_m=_vec(goal),
        seed=seed,
        params=params,
    )


def goal_near_obstacle(
    seed: int = 0,
    *,
    offset_m: float = 0.8,
    radius_m: float = 1.0,
    obstacle: str = "cylinder",
    distance_m: float = 10.0,
    vehicle_radius_m: float = 0.5,
    rho_max_m: float = 3.0,
    start_m: Sequence[float] = (0.0, 0.0, DEFAULT_ALTITUDE_M),
    heading_rad: float | None = 0.0,
    clearance_m: float = DEFAULT_CLEARANCE_M,
) -> World:
    """The report's "goal non-reachable" case: the goal just in front of an obstacle.

    The goal is ``distance_m`` (m) from ``start_m`` (m) along ``heading_rad`` (rad); right
    behind it lies an ``obstacle`` ("cylinder": infinite, vertical; or "sphere") of
    ``radius_m`` (m), placed so that at the goal rho = (distance to its surface) - r equals
    ``offset_m`` (m), r being ``vehicle_radius_m`` (m). With ``offset_m`` below ``rho_max_m``
    (m) the repulsion is active at the goal, where the attraction vanishes, so the field's
    equilibrium lies short of the goal. ``heading_rad=None`` draws the heading from ``seed``;
    otherwise the world does not depend on the seed.
    """
    g = "goal_near_obstacle"
    seed = _seed(g, seed)
    r_v = _number(g, "vehicle_radius_m", vehicle_radius_m, low=0.0)
    rho_max = _number(g, "rho_max_m", rho_max_m, low=0.0, low_open=True)
    offset = _number(g, "offset_m", offset_m, low=0.0, low_open=True, high=rho_max, high_open=True)
    radius = _number(g, "radius_m", radius_m, low=0.0, low_open=True)
    if obstacle not in ("cylinder", "sphere"):
        raise InputError(_where(g), "obstacle", f"{obstacle!r} is not one of 'cylinder', 'sphere'")
    distance = _number(g, "distance_m", distance_m, low=0.0, low_open=True)
    origin = _point(g, "start_m", start_m)
    clearance = _number(g, "clearance_m", clearance_m, low=0.0)
    rng = np.random.default_rng(seed)
    heading = _heading(g, heading_rad, rng)
    goal = _local_to_world(origin, heading, distance, 0.0)
    center = _local_to_world(origin, heading, distance + r_v + offset + radius, 0.0)
    shape: dict[str, Any]
    if obstacle == "cylinder":
        shape = {"type": "cylinder", "center_m": [center[0], center[1]], "radius_m": radius}
    else:
        shape = {"type": "sphere", "center_m": list(center), "radius_m": radius}
    obstacles = [shape]
    start = origin
    _check_clear(g, obstacles, start, goal, clearance)
    params = {
        "offset_m": offset,
        "radius_m": radius,
        "obstacle": obstacle,
        "distance_m": distance,
        "vehicle_radius_m": r_v,
        "rho_max_m": rho_max,
        "start_m": origin,
        "heading_rad": heading,
        "clearance_m": clearance,
    }
    return World(
        name=g,
        description=(
            f"Goal near an obstacle: a {obstacle} of radius {radius:g} m with rho = {offset:g} m "
            f"at the goal (< rho_max = {rho_max:g} m): the repulsion holds the vehicle short"
        ),
        obstacles=obstacles,
        start_m=start,
        goal_m=_vec(goal),
        seed=seed,
        params=params,
    )


GENERATORS: dict[str, Callable[..., World]] = {
    "poisson_forest": poisson_forest,
    "random_spheres": random_spheres,
    "concave_trap": concave_trap,
    "narrow_passage": narrow_passage,
    "goal_near_obstacle": goal_near_obstacle,
}
"""The world generators by name: each ``f(seed, **params) -> World`` (SI units)."""


def generate(name: str, seed: int = 0, **params: Any) -> World:
    """The world of generator ``name`` (a key of ``GENERATORS``) for ``seed`` and keyword
    ``params`` (SI units: m, rad, 1/m^2).

    Unknown names, unknown parameters and bad values raise an ``InputError`` (a ``ValueError``)
    that names the generator and the parameter.
    """
    if name not in GENERATORS:
        raise InputError(
            f"generator '{name}'",
            None,
            f"no such generator; known: {', '.join(sorted(GENERATORS))}",
        )
    generator = GENERATORS[name]
    accepted = [
        p.name
        for p in inspect.signature(generator).parameters.values()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    ]
    for key in params:
        if key not in accepted:
            raise InputError(
                f"generator '{name}'",
                key,
                f"unknown parameter; {name} takes: {', '.join(accepted)}",
            )
    return generator(seed, **params)


def world_to_scenario_dict(world: World, *, duration_s: float = 60.0) -> dict[str, Any]:
    """A scenario dict for ``world`` (SI units: m, rad, s), ready for
    ``quadfield.scenario.toml_writer.dumps``.

    Keys: name (the generator and seed), description, duration_s (s), start and goal
    (``position_m``, and ``yaw_rad`` facing from start to goal), obstacles (copies of the
    world's dicts). Every other setting is left to the scenario defaults.
    """
    duration = _number("world_to_scenario_dict", "duration_s", duration_s, low=0.0, low_open=True)
    dx, dy = world.goal_m[0] - world.start_m[0], world.goal_m[1] - world.start_m[1]
    yaw = math.atan2(dy, dx) if (dx, dy) != (0.0, 0.0) else 0.0
    return {
        "name": f"{world.name}-seed{world.seed}",
        "description": world.description,
        "duration_s": duration,
        "start": {"position_m": [float(v) for v in world.start_m], "yaw_rad": yaw},
        "goal": {"position_m": [float(v) for v in world.goal_m], "yaw_rad": yaw},
        "obstacles": [_plain(obstacle) for obstacle in world.obstacles],
    }


def _plain(value: Any) -> Any:
    """A deep copy with tuples as lists and numpy scalars as Python numbers (for TOML)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
