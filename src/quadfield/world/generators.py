"""Seeded world generators: obstacle fields with a collision-free start and goal (design §14).

Every generator returns a :class:`World`: obstacle dicts in the scenario format (SI units: m,
rad), a start and a goal (m) and the parameters that made it. The same seed gives the same
world; randomness comes only from ``numpy.random.default_rng(seed)``.

Start and goal are guaranteed to lie outside every obstacle inflated by ``clearance_m``
(default 1.0 m: the vehicle's 0.5 m bounding sphere plus a 0.5 m margin; up to 1e-9 m of
rounding; checked with the exact distances of ``world.shapes``): the generators remove or redraw
obstacles to make it so, or refuse the parameters with an ``InputError`` (a ``ValueError``) when
they cannot.

Each generator's parameters are a pydantic model (``PARAMETERS``: ``PoissonForest``,
``RandomSpheres`` ...) whose fields carry the defaults, units and meaning
(``describe_generator`` prints them; ``quadfield world NAME --describe``). As in scenarios,
unknown keys are errors, numbers are numbers (never strings or booleans) and NaN and inf are
refused; a bad value raises one ``InputError`` naming the generator, the key and the problem.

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
import json
import math
from collections.abc import Callable, Sequence
from typing import Annotated, Any, ClassVar, Literal, NamedTuple, TypeVar

import annotated_types
import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
    model_validator,
)
from pydantic_core import PydanticCustomError

from quadfield.errors import InputError, brief
from quadfield.world.domain import MAX_DIVERGENCE_M, MAX_TIME_S, MIN_SIZE_M, WORLD_LIMIT_M
from quadfield.world.obstacles import ObstacleError, world_arrays
from quadfield.world.shapes import nearest

DEFAULT_CLEARANCE_M = 1.0
"""Default clearance of start and goal (m): 0.5 m bounding sphere plus a 0.5 m margin."""
DEFAULT_ALTITUDE_M = 7.0
"""Default flight altitude of start and goal (m), the report's."""
MAX_OBSTACLES = 100_000
"""Largest (expected) number of obstacles a generator accepts."""
CLEARANCE_TOLERANCE_M = 1e-9
"""Rounding allowed in the clearance guarantee (m): a start placed exactly ``clearance_m`` from
a surface may compute a hair closer."""
MAX_DENSITY_PER_M2 = 1e12
"""Largest tree density (1/m^2); the expected count (density times area) is bounded by
``MAX_OBSTACLES``."""
DEFAULT_DIVERGENCE_M = 1e4
"""The scenarios' default ``limits.divergence_m`` (m); a world reaching farther than half of it
from the origin gets its own, twice its reach (``world_to_scenario_dict``)."""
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


# --- parameter models ------------------------------------------------------------------------


def _plain_number(value: Any) -> Any:
    """numpy scalars as Python numbers (a numpy bool stays as it is, and is refused)."""
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


Num = Annotated[
    float,
    Field(strict=True, ge=-WORLD_LIMIT_M, le=WORLD_LIMIT_M),
    BeforeValidator(_plain_number),
]
"""A number: int or float (numpy scalars too), never a string or a bool; finite (the models
refuse NaN and inf) and within the world's limit (+-``WORLD_LIMIT_M``, ``world.domain``)."""
Positive = Annotated[Num, Field(gt=0.0)]
NonNegative = Annotated[Num, Field(ge=0.0)]
Density = Annotated[
    float, Field(strict=True, ge=0.0, le=MAX_DENSITY_PER_M2), BeforeValidator(_plain_number)
]
"""A density (1/m^2), at most ``MAX_DENSITY_PER_M2`` (the expected count is checked too)."""
Size = Annotated[Num, Field(ge=MIN_SIZE_M)]
"""An obstacle size (m): in [MIN_SIZE_M, WORLD_LIMIT_M]."""
Count = Annotated[int, Field(strict=True, ge=0, le=MAX_OBSTACLES), BeforeValidator(_plain_number)]


def _ordered(pair: tuple[float, float]) -> tuple[float, float]:
    if pair[0] > pair[1]:
        raise PydanticCustomError(
            "reversed",
            "reversed: low {low} m is greater than high {high} m",
            {"low": pair[0], "high": pair[1]},
        )
    return pair


def _nonempty(pair: tuple[float, float]) -> tuple[float, float]:
    if not pair[0] < pair[1]:
        raise PydanticCustomError(
            "empty",
            "empty: min {low} m is not less than max {high} m",
            {"low": pair[0], "high": pair[1]},
        )
    return pair


def _random_is_none(value: Any) -> Any:
    return None if isinstance(value, str) and value == "random" else value


RadiusRange = Annotated[tuple[Size, Size], AfterValidator(_ordered)]
"""Radii (low, high) (m) with 0 < low <= high."""
Interval = Annotated[tuple[Num, Num], AfterValidator(_nonempty)]
"""One axis (min, max) (m) of a region, min < max."""
Point = tuple[Num, Num, Num]
"""A position (x, y, z) (m)."""
Heading = Annotated[
    Annotated[Num, Field(ge=-100.0, le=100.0)] | None, BeforeValidator(_random_is_none)
]
"""A heading (rad) within +-100 rad, or None (or "random") to draw it from the seed."""


def param(default: Any, unit: str, meaning: str, *, shape: str = "", accepts: str = "") -> Any:
    """A generator parameter's pydantic ``Field``: its default (SI units), its unit (``"m"``,
    ``"1/m^2"``; empty for a pure number), what it means and, for a list, the shape it takes
    (``"[low, high]"``); ``accepts`` says what values it takes where the type's own bounds do
    not. ``describe_generator`` prints them; errors quote the shape."""
    return Field(
        default,
        description=meaning,
        json_schema_extra={"unit": unit, "shape": shape, "accepts": accepts},
    )


def _cross(key: str, problem: str) -> PydanticCustomError:
    """A check across parameters, blamed on ``key``."""
    return PydanticCustomError("cross", "{problem}", {"key": key, "problem": problem})


class GeneratorParams(BaseModel):
    """Base of the generators' parameter models: unknown keys, NaN and inf are errors, numbers
    are numbers (never strings or booleans), defaults are checked too. SI units (m, rad)."""

    model_config = ConfigDict(
        extra="forbid", allow_inf_nan=False, frozen=True, validate_default=True
    )

    summary: ClassVar[str] = ""
    """What the generator builds, one sentence (for listings)."""


class PoissonForest(GeneratorParams):
    """Parameters of ``poisson_forest``."""

    summary: ClassVar[str] = (
        "Infinite vertical cylinders at the points of a homogeneous Poisson process over a "
        "region (a forest), start and goal outside its two x-sides."
    )

    density_per_m2: Density = param(
        0.1, "1/m^2", "mean number of trees per unit area of the region"
    )
    radius_range_m: RadiusRange = param(
        (0.2, 0.6),
        "m",
        "tree radii, drawn uniformly in [low, high]",
        shape="[low, high]",
        accepts="[low, high] with 0 < low <= high",
    )
    region_m: tuple[Interval, Interval] = param(
        ((0.0, 20.0), (0.0, 20.0)),
        "m",
        "where the tree axes stand (uniformly)",
        shape="[[xmin, xmax], [ymin, ymax]]",
        accepts="[[xmin, xmax], [ymin, ymax]] with min < max",
    )
    clearance_m: NonNegative = param(
        DEFAULT_CLEARANCE_M,
        "m",
        "trees whose surface comes this close to start or goal are removed",
    )
    standoff_m: NonNegative = param(
        1.0, "m", "start before xmin and goal after xmax by this much, at mid-y"
    )
    altitude_m: Num = param(DEFAULT_ALTITUDE_M, "m", "height z of start and goal")

    @model_validator(mode="after")
    def _not_too_many(self) -> PoissonForest:
        (x0, x1), (y0, y1) = self.region_m
        area = (x1 - x0) * (y1 - y0)
        expected = self.density_per_m2 * area
        if not expected <= MAX_OBSTACLES:
            raise _cross(
                "density_per_m2",
                f"{self.density_per_m2} /m^2 over {area:.6g} m^2 expects {expected:.6g} trees, "
                f"more than {MAX_OBSTACLES}",
            )
        return self


class RandomSpheres(GeneratorParams):
    """Parameters of ``random_spheres``."""

    summary: ClassVar[str] = (
        "A fixed number of spheres, centres and radii uniform, in a box region with start and "
        "goal at two opposite corners."
    )

    count: Count = param(20, "", "number of spheres")
    radius_range_m: RadiusRange = param(
        (0.3, 1.0),
        "m",
        "sphere radii, drawn uniformly in [low, high]",
        shape="[low, high]",
        accepts="[low, high] with 0 < low <= high",
    )
    region_m: tuple[Interval, Interval, Interval] = param(
        ((0.0, 20.0), (0.0, 20.0), (2.0, 12.0)),
        "m",
        "where the centres lie (uniformly); start at (xmin, ymin), goal at (xmax, ymax), both "
        "at mid-height",
        shape="[[xmin, xmax], [ymin, ymax], [zmin, zmax]]",
        accepts="[[xmin, xmax], [ymin, ymax], [zmin, zmax]] with min < max",
    )
    clearance_m: NonNegative = param(
        DEFAULT_CLEARANCE_M,
        "m",
        "a sphere whose surface comes this close to start or goal is drawn again",
    )


_START = param(
    (0.0, 0.0, DEFAULT_ALTITUDE_M),
    "m",
    "the start; the world is built around it",
    shape="[x, y, z]",
)
_HEADING = param(
    0.0,
    "rad",
    'direction from the start towards the goal in the xy plane; "random" (None in Python) '
    "draws it from the seed, otherwise the world does not depend on the seed",
    accepts='>= -100, <= 100, or "random"',
)
_CLEARANCE = param(
    DEFAULT_CLEARANCE_M,
    "m",
    "start and goal must be this far from every surface, or the parameters are refused",
)


class ConcaveTrap(GeneratorParams):
    """Parameters of ``concave_trap``."""

    summary: ClassVar[str] = (
        "A U of three boxes around the start, open away from the goal: a plain potential field "
        "stops in front of its bottom."
    )

    width_m: Size = param(4.0, "m", "width of the pocket between the arms")
    depth_m: Size = param(3.0, "m", "depth of the pocket, mouth to the bottom's inner face")
    thickness_m: Size = param(0.4, "m", "wall thickness")
    height_m: Size = param(10.0, "m", "wall height, centred on the start's altitude")
    goal_distance_m: Positive = param(
        3.0, "m", "the goal lies this far behind the bottom's outer face"
    )
    start_m: Point = _START
    heading_rad: Heading = _HEADING
    clearance_m: NonNegative = _CLEARANCE


class NarrowPassage(GeneratorParams):
    """Parameters of ``narrow_passage``."""

    summary: ClassVar[str] = "A wall of two boxes with a gap, across the way from start to goal."

    gap_m: Positive = param(
        1.4, "m", "width of the gap", accepts="> 0, leaving both wall segments a length"
    )
    wall_length_m: Size = param(
        10.0, "m", "whole length of the wall, gap included, centred on the start-goal line"
    )
    thickness_m: Size = param(0.4, "m", "wall thickness")
    height_m: Size = param(10.0, "m", "wall height, centred on the start's altitude")
    gap_offset_m: Num = param(0.0, "m", "the gap's centre lies this far left of the line")
    wall_distance_m: Positive = param(5.0, "m", "the wall's mid-plane lies this far ahead")
    goal_distance_m: Positive = param(5.0, "m", "the goal lies this far beyond the mid-plane")
    start_m: Point = _START
    heading_rad: Heading = _HEADING
    clearance_m: NonNegative = _CLEARANCE

    @model_validator(mode="after")
    def _gap_fits(self) -> NarrowPassage:
        half = 0.5 * self.wall_length_m
        lo_edge = self.gap_offset_m - 0.5 * self.gap_m
        hi_edge = self.gap_offset_m + 0.5 * self.gap_m
        if not (-half < lo_edge and hi_edge < half):
            raise _cross(
                "gap_m",
                f"a gap of {self.gap_m} m at offset {self.gap_offset_m} m does not fit inside "
                f"a wall of {self.wall_length_m} m: both wall segments need a positive length",
            )
        return self


class GoalNearObstacle(GeneratorParams):
    """Parameters of ``goal_near_obstacle``."""

    summary: ClassVar[str] = (
        "The goal within the repulsion's reach of an obstacle, so that repulsion and attraction "
        "balance before the goal."
    )

    offset_m: Positive = param(
        0.8,
        "m",
        "rho at the goal: its distance to the obstacle's surface minus vehicle_radius_m",
        accepts="> 0, < rho_max_m",
    )
    radius_m: Size = param(1.0, "m", "the obstacle's radius")
    obstacle: Literal["cylinder", "sphere"] = param(
        "cylinder",
        "",
        "the obstacle behind the goal: an infinite vertical cylinder or a sphere",
        accepts='"cylinder" or "sphere"',
    )
    distance_m: Positive = param(10.0, "m", "the goal lies this far from the start")
    vehicle_radius_m: NonNegative = param(
        0.5, "m", "the vehicle's bounding sphere (navigation.radius_m)"
    )
    rho_max_m: Positive = param(3.0, "m", "influence distance of the repulsion (navigation)")
    start_m: Point = _START
    heading_rad: Heading = _HEADING
    clearance_m: NonNegative = _CLEARANCE

    @model_validator(mode="after")
    def _repulsion_reaches_the_goal(self) -> GoalNearObstacle:
        if not self.offset_m < self.rho_max_m:
            raise _cross(
                "offset_m",
                f"{self.offset_m} m must be less than rho_max_m = {self.rho_max_m} m, or the "
                "repulsion does not reach the goal",
            )
        return self


_SEED = TypeAdapter(
    Annotated[int, Field(strict=True, ge=0, le=2**63 - 1), BeforeValidator(_plain_number)]
)


def _where(generator: str) -> str:
    return f"generator '{generator}'"


def _short(value: Any) -> str:
    return brief(value, 80)


_BOUND_WORDS = {
    "greater_than": ("gt", "greater than"),
    "greater_than_equal": ("ge", "greater than or equal to"),
    "less_than": ("lt", "less than"),
    "less_than_equal": ("le", "less than or equal to"),
}


def _input_error(
    generator: str, model: type[GeneratorParams], given: dict[str, Any], exc: ValidationError
) -> InputError:
    """The first problem of ``exc`` as one InputError naming the generator and the key
    (``region_m[1]`` for an item of a list), counting the other parameters with problems."""
    errors = exc.errors(include_url=False)
    err = errors[0]
    loc = err["loc"]
    top = str(loc[0]) if loc else ""
    key = top + "".join(f"[{part}]" for part in loc[1:] if isinstance(part, int))
    ctx = err.get("ctx") or {}
    field = model.model_fields.get(top)
    extra = field.json_schema_extra if field is not None else None
    shape = extra.get("shape", "") if isinstance(extra, dict) else ""
    # the other parameters with a problem (a list of the wrong shape is one problem)
    others = {str(e["loc"][0]) for e in errors[1:] if e["loc"]} - {top}
    if err["type"] == "extra_forbidden":
        problem = f"unknown parameter; {generator} takes: {', '.join(model.model_fields)}"
    elif err["type"] == "cross":
        key, problem = ctx["key"], ctx["problem"]
    elif err["type"] in ("reversed", "empty"):
        problem = err["msg"]
    elif shape and err["type"] in ("tuple_type", "too_long", "too_short", "missing"):
        key, unit = top, extra.get("unit", "") if isinstance(extra, dict) else ""
        problem = f"expected {shape}{f' ({unit})' if unit else ''}, got {_short(given[top])}"
    elif err["type"] in _BOUND_WORDS:  # the bound in %g, not pydantic's long decimal
        bound, words = _BOUND_WORDS[err["type"]]
        problem = f"Input should be {words} {ctx[bound]:g} (got {_short(err.get('input'))})"
    else:
        problem = f"{err['msg']} (got {_short(err.get('input'))})"
    if others:
        problem += f" (and {len(others)} more problem{'s' if len(others) > 1 else ''})"
    return InputError(_where(generator), key, problem)


_Model = TypeVar("_Model", bound=GeneratorParams)


def _checked(generator: str, model: type[_Model], arguments: dict[str, Any]) -> tuple[int, _Model]:
    """A generator's seed and its other arguments, validated: ``(seed, model)``; an
    InputError naming the generator and the key otherwise."""
    given = dict(arguments)
    try:
        seed = _SEED.validate_python(given.pop("seed"))
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        raise InputError(
            _where(generator), "seed", f"{err['msg']} (got {_short(err.get('input'))})"
        ) from None
    try:
        return seed, model.model_validate(given)
    except ValidationError as exc:
        raise _input_error(generator, model, given, exc) from None


def _heading(heading_rad: float | None, rng: np.random.Generator) -> float:
    """The heading (rad): as given, or drawn uniformly in [-pi, pi) when None."""
    if heading_rad is None:
        return float(rng.uniform(-math.pi, math.pi))
    return heading_rad


# --- geometry --------------------------------------------------------------------------------


def _check_clear(
    generator: str, obstacles: list[dict[str, Any]], start: Vec3, goal: Vec3, clearance: float
) -> None:
    """InputError unless every coordinate is finite and start and goal are at least
    ``clearance`` (m) from every obstacle (to ``CLEARANCE_TOLERANCE_M``), by the exact
    distances of ``world.shapes``."""
    numbers = [*start, *goal]
    for obstacle in obstacles:
        for value in obstacle.values():
            if isinstance(value, list):
                numbers += value
            elif isinstance(value, float):
                numbers.append(value)
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in numbers):
        raise InputError(
            _where(generator), None, "these parameters give coordinates that are not finite"
        )
    if not all(abs(v) <= WORLD_LIMIT_M for v in numbers):
        raise InputError(
            _where(generator),
            None,
            f"these parameters place start, goal or an obstacle beyond the world's limit "
            f"(+-{WORLD_LIMIT_M:g} m)",
        )
    try:
        kinds, data = world_arrays(obstacles)
    except ObstacleError as exc:
        raise InputError(
            _where(generator), None, f"these parameters give an impossible {exc}"
        ) from None
    for label, point in (("start", start), ("goal", goal)):
        i, d, _, _, _ = nearest(kinds, data, *point)
        if i >= 0 and not d >= clearance - CLEARANCE_TOLERANCE_M:
            raise InputError(
                _where(generator),
                None,
                f"these parameters put the {label} {_fmt(point)} m {d:.6g} m from the "
                f"surface of obstacle {i} ({obstacles[i]['type']}), less than clearance_m = "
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
    # first of all, while locals() holds only the arguments
    seed, p = _checked("poisson_forest", PoissonForest, locals())
    g = "poisson_forest"
    density = p.density_per_m2
    r_lo, r_hi = p.radius_range_m
    (x0, x1), (y0, y1) = p.region_m
    clearance, standoff, altitude = p.clearance_m, p.standoff_m, p.altitude_m
    area = (x1 - x0) * (y1 - y0)
    expected = density * area  # as PoissonForest checked it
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
    params = {**p.model_dump(), "n_sampled": n, "n_removed": int(n - keep.sum())}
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
    # first of all, while locals() holds only the arguments
    seed, p = _checked("random_spheres", RandomSpheres, locals())
    g = "random_spheres"
    count, clearance = p.count, p.clearance_m
    r_lo, r_hi = p.radius_range_m
    (x0, x1), (y0, y1), (z0, z1) = p.region_m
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
    params = p.model_dump()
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
    # first of all, while locals() holds only the arguments
    seed, p = _checked("concave_trap", ConcaveTrap, locals())
    g = "concave_trap"
    w, depth, t, h = p.width_m, p.depth_m, p.thickness_m, p.height_m
    behind, origin, clearance = p.goal_distance_m, p.start_m, p.clearance_m
    rng = np.random.default_rng(seed)
    heading = _heading(p.heading_rad, rng)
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
    params = {**p.model_dump(), "heading_rad": heading}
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
    # first of all, while locals() holds only the arguments
    seed, p = _checked("narrow_passage", NarrowPassage, locals())
    g = "narrow_passage"
    gap, length, t, h = p.gap_m, p.wall_length_m, p.thickness_m, p.height_m
    offset, ahead, beyond = p.gap_offset_m, p.wall_distance_m, p.goal_distance_m
    origin, clearance = p.start_m, p.clearance_m
    lo_edge, hi_edge = offset - 0.5 * gap, offset + 0.5 * gap
    rng = np.random.default_rng(seed)
    heading = _heading(p.heading_rad, rng)
    end = 0.5 * length
    obstacles = [
        _box(origin, heading, (ahead, 0.5 * (hi_edge + end)), (t, end - hi_edge), h),  # left
        _box(origin, heading, (ahead, 0.5 * (lo_edge - end)), (t, lo_edge + end), h),  # right
    ]
    start = origin
    goal = _local_to_world(origin, heading, ahead + beyond, 0.0)
    _check_clear(g, obstacles, start, goal, clearance)
    params = {**p.model_dump(), "heading_rad": heading}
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
    # first of all, while locals() holds only the arguments
    seed, p = _checked("goal_near_obstacle", GoalNearObstacle, locals())
    g = "goal_near_obstacle"
    r_v, rho_max, offset, radius = p.vehicle_radius_m, p.rho_max_m, p.offset_m, p.radius_m
    kind, distance, origin, clearance = p.obstacle, p.distance_m, p.start_m, p.clearance_m
    rng = np.random.default_rng(seed)
    heading = _heading(p.heading_rad, rng)
    goal = _local_to_world(origin, heading, distance, 0.0)
    center = _local_to_world(origin, heading, distance + r_v + offset + radius, 0.0)
    shape: dict[str, Any]
    if kind == "cylinder":
        shape = {"type": "cylinder", "center_m": [center[0], center[1]], "radius_m": radius}
    else:
        shape = {"type": "sphere", "center_m": list(center), "radius_m": radius}
    obstacles = [shape]
    start = origin
    _check_clear(g, obstacles, start, goal, clearance)
    params = {**p.model_dump(), "heading_rad": heading}
    return World(
        name=g,
        description=(
            f"Goal near an obstacle: a {kind} of radius {radius:g} m with rho = {offset:g} m "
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
PARAMETERS: dict[str, type[GeneratorParams]] = {
    "poisson_forest": PoissonForest,
    "random_spheres": RandomSpheres,
    "concave_trap": ConcaveTrap,
    "narrow_passage": NarrowPassage,
    "goal_near_obstacle": GoalNearObstacle,
}
"""The parameter model of each generator: field names, defaults (SI units), units, meaning."""


def _known(name: str) -> type[GeneratorParams]:
    if not isinstance(name, str):
        raise InputError(
            "generator", None, f"expected a generator name (str), got {type(name).__name__}"
        )
    if name not in GENERATORS:
        raise InputError(
            _where(name), None, f"no such generator; known: {', '.join(sorted(GENERATORS))}"
        )
    return PARAMETERS[name]


def generate(name: str, seed: int = 0, **params: Any) -> World:
    """The world of generator ``name`` (a key of ``GENERATORS``) for ``seed`` and keyword
    ``params`` (SI units: m, rad, 1/m^2; see ``PARAMETERS`` or ``describe_generator``).

    Unknown names, unknown parameters and bad values raise an ``InputError`` (a ``ValueError``)
    that names the generator and the parameter.
    """
    model = _known(name)
    for key in params:
        if key not in model.model_fields or key == "seed":
            raise InputError(
                _where(name),
                key,
                f"unknown parameter; {name} takes: {', '.join(model.model_fields)}",
            )
    return GENERATORS[name](seed, **params)


class ParameterDoc(NamedTuple):
    """One generator parameter as documented: key, default (TOML text, SI units), unit
    (``"m"``; empty for a pure number), accepted values and meaning."""

    key: str
    default: str
    unit: str
    accepts: str
    meaning: str


def _toml(value: Any) -> str:
    """``value`` (a number, string, bool or nested tuple) as TOML text."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


def _bounds(metadata: list[Any]) -> str:
    """The numeric bounds among a field's constraints, as text: ``> 0``, ``0 to 100``."""
    low = high = ""
    for item in metadata:
        if isinstance(item, annotated_types.Gt):
            low = f"> {item.gt:g}"
        elif isinstance(item, annotated_types.Ge):
            low = f">= {item.ge:g}"
        elif isinstance(item, annotated_types.Lt):
            high = f"< {item.lt:g}"
        elif isinstance(item, annotated_types.Le):
            high = f"<= {item.le:g}"
    return ", ".join(b for b in (low, high) if b)


def parameter_docs(name: str) -> list[ParameterDoc]:
    """The parameters of generator ``name`` in order, with defaults (SI units), units and
    meaning, from its model in ``PARAMETERS``; an InputError for an unknown name."""
    docs = []
    for key, field in _known(name).model_fields.items():
        extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
        shape = str(extra.get("shape", ""))
        accepts = str(extra.get("accepts", "")) or shape or _bounds(field.metadata)
        if field.annotation is int:
            accepts = f"an integer {accepts}".strip()
        accepts = accepts or "any number"
        docs.append(
            ParameterDoc(
                key=key,
                default=_toml(field.default),
                unit=str(extra.get("unit", "")),
                accepts=accepts,
                meaning=field.description or "",
            )
        )
    return docs


def summary(name: str) -> str:
    """What generator ``name`` builds, one whole sentence (SI units where it names any)."""
    return _known(name).summary


def describe_generator(name: str) -> str:
    """Generator ``name``'s summary and every parameter: ``key = default (unit)`` (TOML values,
    SI units) and what it accepts and means, as text for ``quadfield world NAME --describe``."""
    lines = [f"{name}: {summary(name)}", "", "parameters (--param KEY=VALUE, TOML values):"]
    for doc in parameter_docs(name):
        unit = f"  ({doc.unit})" if doc.unit else ""
        lines.append(f"  {doc.key} = {doc.default}{unit}")
        lines.append(f"      {doc.meaning}; accepts {doc.accepts}")
    return "\n".join(lines) + "\n"


_DURATION = TypeAdapter(
    Annotated[
        float,
        Field(strict=True, gt=0.0, le=MAX_TIME_S, allow_inf_nan=False),
        BeforeValidator(_plain_number),
    ]
)


def world_to_scenario_dict(world: World, *, duration_s: float = 60.0) -> dict[str, Any]:
    """A scenario dict for ``world`` (SI units: m, rad, s), ready for
    ``quadfield.scenario.toml_writer.dumps``.

    Keys: name (the generator and seed), description, duration_s (s), start and goal
    (``position_m``, and ``yaw_rad`` facing from start to goal), obstacles (copies of the
    world's dicts). Every other setting is left to the scenario defaults.
    """
    if not isinstance(world, World):
        raise InputError(
            "world_to_scenario_dict", "world", f"expected a World, got {type(world).__name__}"
        )
    try:
        duration = _DURATION.validate_python(duration_s)
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        raise InputError(
            f"world '{world.name}'",
            "duration_s",
            f"{err['msg']} (got {_short(err.get('input'))})",
        ) from None
    dx, dy = world.goal_m[0] - world.start_m[0], world.goal_m[1] - world.start_m[1]
    yaw = math.atan2(dy, dx) if (dx, dy) != (0.0, 0.0) else 0.0
    data: dict[str, Any] = {
        "name": f"{world.name}-seed{world.seed}",
        "description": world.description,
        "duration_s": duration,
        "start": {"position_m": [float(v) for v in world.start_m], "yaw_rad": yaw},
        "goal": {"position_m": [float(v) for v in world.goal_m], "yaw_rad": yaw},
        "obstacles": [_plain(obstacle) for obstacle in world.obstacles],
    }
    far = max(math.hypot(*world.start_m), math.hypot(*world.goal_m))
    if 2.0 * far > DEFAULT_DIVERGENCE_M:  # start and goal must lie within divergence_m
        data["limits"] = {"divergence_m": min(MAX_DIVERGENCE_M, 2.0 * far)}
    return data


def _plain(value: Any) -> Any:
    """A deep copy with tuples as lists and numpy scalars as Python numbers (for TOML)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
