"""World generators: reproducible, statistically right, with a start and goal that are clear.

Distances are computed here from the obstacle dicts with plain numpy geometry (closest points),
independently of the generators' own checks and of quadfield's kernels.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from quadfield.errors import InputError
from quadfield.scenario import toml_writer
from quadfield.world import generators
from quadfield.world.generators import (
    GENERATORS,
    PARAMETERS,
    World,
    concave_trap,
    describe_generator,
    generate,
    goal_near_obstacle,
    narrow_passage,
    parameter_docs,
    poisson_forest,
    random_spheres,
    summary,
    world_to_scenario_dict,
)

SEEDED = {
    "poisson_forest": {},
    "random_spheres": {},
    "concave_trap": {"heading_rad": None},
    "narrow_passage": {"heading_rad": None},
    "goal_near_obstacle": {"heading_rad": None},
}
"""Parameters that make every generator depend on its seed."""
PROPERTY = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# --- independent geometry --------------------------------------------------------------------


def yaw_matrix(psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def box_frame(obstacle: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre, rotation world-from-box, half sizes) of a box dict."""
    assert set(obstacle) == {"type", "center_m", "size_m", "yaw_rad"}
    return (
        np.asarray(obstacle["center_m"], dtype=float),
        yaw_matrix(obstacle["yaw_rad"]),
        0.5 * np.asarray(obstacle["size_m"], dtype=float),
    )


def surface_distance(obstacle: dict, point) -> float:
    """Signed distance (m) from ``point`` to the obstacle's surface, negative inside."""
    p = np.asarray(point, dtype=float)
    kind = obstacle["type"]
    if kind == "sphere":
        assert set(obstacle) == {"type", "center_m", "radius_m"}
        return float(np.linalg.norm(p - np.asarray(obstacle["center_m"])) - obstacle["radius_m"])
    if kind == "cylinder":
        assert set(obstacle) == {"type", "center_m", "radius_m"}
        axis_xy = np.asarray(obstacle["center_m"][:2])
        return float(np.linalg.norm(p[:2] - axis_xy) - obstacle["radius_m"])
    if kind == "box":
        c, R, h = box_frame(obstacle)
        local = R.T @ (p - c)
        closest = np.clip(local, -h, h)
        outside = float(np.linalg.norm(local - closest))
        if outside > 0.0:
            return outside
        return -float(np.min(h - np.abs(local)))
    raise AssertionError(f"unexpected obstacle type {kind}")


def segment_hits_box(a, b, obstacle: dict) -> bool:
    """Whether the segment a-b meets the (closed) box: slab test in the box frame."""
    c, R, h = box_frame(obstacle)
    pa, pb = R.T @ (np.asarray(a) - c), R.T @ (np.asarray(b) - c)
    d = pb - pa
    t0, t1 = 0.0, 1.0
    for k in range(3):
        if abs(d[k]) < 1e-15:
            if abs(pa[k]) > h[k]:
                return False
            continue
        lo, hi = sorted(((-h[k] - pa[k]) / d[k], (h[k] - pa[k]) / d[k]))
        t0, t1 = max(t0, lo), min(t1, hi)
        if t0 > t1:
            return False
    return True


def local(world: World, point) -> np.ndarray:
    """``point`` in the frame of the world's heading, origin at the start (m)."""
    return yaw_matrix(world.params["heading_rad"]).T @ (np.asarray(point) - world.start_m)


def assert_clear(world: World, clearance: float) -> None:
    for label, point in (("start", world.start_m), ("goal", world.goal_m)):
        for i, obstacle in enumerate(world.obstacles):
            d = surface_distance(obstacle, point)
            assert d >= clearance - 1e-9, f"{label} is {d} m from obstacle {i}: {obstacle}"


def assert_plain(value) -> None:
    """Only Python builtins (TOML-writable): no numpy scalars, no tuples in obstacle dicts."""
    if isinstance(value, dict):
        for k, v in value.items():
            assert type(k) is str
            assert_plain(v)
    elif isinstance(value, list):
        for v in value:
            assert_plain(v)
    else:
        assert type(value) in (str, float, int, bool), f"{value!r} is a {type(value)}"


# --- reproducibility -------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_same_seed_same_world(name):
    a = generate(name, 7, **SEEDED[name])
    b = generate(name, 7, **SEEDED[name])
    assert a == b
    assert a is not b and a.obstacles is not b.obstacles


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_different_seeds_differ(name):
    worlds = [generate(name, seed, **SEEDED[name]) for seed in range(5)]
    signatures = {repr(w.obstacles) + repr(w.goal_m) for w in worlds}
    assert len(signatures) == 5
    assert [w.seed for w in worlds] == list(range(5))


@pytest.mark.parametrize("name", ["concave_trap", "narrow_passage", "goal_near_obstacle"])
def test_fixed_heading_does_not_depend_on_the_seed(name):
    a, b = generate(name, 0), generate(name, 123)
    assert a.obstacles == b.obstacles and a.goal_m == b.goal_m
    assert a.params["heading_rad"] == 0.0


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_generate_is_the_generator(name):
    assert generate(name, 3, **SEEDED[name]) == GENERATORS[name](3, **SEEDED[name])


def test_world_is_frozen():
    world = generate("poisson_forest", 0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        world.seed = 1  # type: ignore[misc]


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_obstacles_are_plain_python(name):
    world = generate(name, 2, **SEEDED[name])
    assert_plain(world.obstacles)
    assert all(type(v) is float for v in (*world.start_m, *world.goal_m))
    assert type(world.seed) is int


# --- Poisson forest statistics ---------------------------------------------------------------


def test_poisson_count_mean_and_dispersion():
    density, region = 0.1, ((0.0, 20.0), (0.0, 20.0))
    lam = density * 400.0
    counts = np.array(
        [
            poisson_forest(seed, density_per_m2=density, region_m=region).params["n_sampled"]
            for seed in range(400)
        ]
    )
    n = counts.size
    assert abs(counts.mean() - lam) < 3.0 * math.sqrt(lam / n)
    # sample variance of a Poisson count: Var(s^2) ~ (mu4 - sigma^4) / n = (lam + 2 lam^2) / n
    var_se = math.sqrt((lam + 2.0 * lam**2) / n)
    assert abs(counts.var(ddof=1) - lam) < 3.0 * var_se


def test_poisson_count_scales_with_density_and_area():
    for density, region in [(0.02, ((0, 30), (0, 10))), (0.5, ((-5, 5), (2, 6)))]:
        area = (region[0][1] - region[0][0]) * (region[1][1] - region[1][0])
        lam = density * area
        counts = [
            poisson_forest(s, density_per_m2=density, region_m=region).params["n_sampled"]
            for s in range(200)
        ]
        assert abs(np.mean(counts) - lam) < 3.0 * math.sqrt(lam / 200)


def test_poisson_trees_are_uniform_in_the_region_with_radii_in_range():
    region, radii_range = ((-3.0, 17.0), (5.0, 15.0)), (0.25, 0.5)
    xs, ys, rs = [], [], []
    for seed in range(100):
        world = poisson_forest(
            seed, region_m=region, radius_range_m=radii_range, standoff_m=5.0, density_per_m2=0.2
        )
        assert world.params["n_removed"] == 0  # far standoff: the process is untouched
        assert len(world.obstacles) == world.params["n_sampled"]
        for obstacle in world.obstacles:
            assert obstacle["type"] == "cylinder" and len(obstacle["center_m"]) == 2
            x, y = obstacle["center_m"]
            assert region[0][0] <= x <= region[0][1] and region[1][0] <= y <= region[1][1]
            assert radii_range[0] <= obstacle["radius_m"] <= radii_range[1]
            xs.append(x)
            ys.append(y)
            rs.append(obstacle["radius_m"])
    total = len(xs)
    for values, (lo, hi) in ((xs, region[0]), (ys, region[1]), (rs, radii_range)):
        se = (hi - lo) / math.sqrt(12.0 * total)  # uniform: sd (hi - lo) / sqrt(12)
        assert abs(np.mean(values) - 0.5 * (lo + hi)) < 3.0 * se


def test_poisson_start_and_goal_on_opposite_sides_outside_the_region():
    world = poisson_forest(0, region_m=((2.0, 12.0), (-4.0, 4.0)), standoff_m=1.5, altitude_m=3.0)
    assert world.start_m == (0.5, 0.0, 3.0)
    assert world.goal_m == (13.5, 0.0, 3.0)


def test_poisson_removes_trees_around_start_and_goal():
    removed = 0
    for seed in range(30):
        world = poisson_forest(seed, density_per_m2=1.0, standoff_m=0.0, clearance_m=1.5)
        assert len(world.obstacles) == world.params["n_sampled"] - world.params["n_removed"]
        assert_clear(world, 1.5)
        removed += world.params["n_removed"]
    assert removed > 0


def test_poisson_zero_density_is_an_empty_forest():
    world = poisson_forest(4, density_per_m2=0.0)
    assert world.obstacles == [] and world.params["n_sampled"] == 0


# --- random spheres --------------------------------------------------------------------------


def test_random_spheres_count_region_radii():
    region = ((0.0, 20.0), (0.0, 20.0), (2.0, 12.0))
    for seed in range(20):
        world = random_spheres(seed, count=25, radius_range_m=(0.3, 1.0), region_m=region)
        assert len(world.obstacles) == 25
        for obstacle in world.obstacles:
            c = obstacle["center_m"]
            assert all(lo <= v <= hi for v, (lo, hi) in zip(c, region, strict=True))
            assert 0.3 <= obstacle["radius_m"] <= 1.0
        assert world.start_m == (0.0, 0.0, 7.0) and world.goal_m == (20.0, 20.0, 7.0)


def test_random_spheres_refuse_a_region_with_no_room():
    with pytest.raises(ValueError, match="no place found"):
        random_spheres(0, count=3, region_m=((0, 1), (0, 1), (0, 1)), radius_range_m=(2, 3))


# --- start and goal are clear ----------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(GENERATORS))
@pytest.mark.parametrize("seed", range(8))
def test_start_and_goal_clear_of_every_obstacle(name, seed):
    world = generate(name, seed, **SEEDED[name])
    assert world.obstacles
    assert_clear(world, world.params["clearance_m"])
    assert world.params["clearance_m"] == 1.0  # 0.5 m bounding sphere + 0.5 m margin


def test_clearance_parameter_is_honoured():
    for seed in range(10):
        assert_clear(poisson_forest(seed, clearance_m=2.5, density_per_m2=0.5), 2.5)
        assert_clear(random_spheres(seed, count=40, clearance_m=3.0), 3.0)


# --- the concave trap ------------------------------------------------------------------------


def _trap_checks(world: World) -> None:
    bottom, left, right = world.obstacles
    p = world.params
    start, goal = world.start_m, world.goal_m
    # the goal is behind the bottom: beyond the bottom's far face along the heading
    bottom_far = local(world, bottom["center_m"])[0] + 0.5 * bottom["size_m"][0]
    assert local(world, goal)[0] > bottom_far
    assert local(world, goal)[0] == pytest.approx(bottom_far + p["goal_distance_m"])
    # the straight segment start-goal crosses the bottom (and no arm)
    assert segment_hits_box(start, goal, bottom)
    assert not segment_hits_box(start, goal, left) and not segment_hits_box(start, goal, right)
    # the start is inside the U: between the arms, within their length, in front of the bottom
    s_left, s_right = local(world, left["center_m"]), local(world, right["center_m"])
    assert s_right[1] + 0.5 * right["size_m"][1] < 0.0 < s_left[1] - 0.5 * left["size_m"][1]
    assert abs(s_left[0]) < 0.5 * left["size_m"][0] and abs(s_right[0]) < 0.5 * right["size_m"][0]
    inner_gap = (s_left[1] - 0.5 * left["size_m"][1]) - (s_right[1] + 0.5 * right["size_m"][1])
    assert inner_gap == pytest.approx(p["width_m"])
    # ... and the U is open away from the goal: backwards from the start, nothing is hit
    back = np.asarray(start) - 100.0 * (np.asarray(goal) - np.asarray(start))
    assert not any(segment_hits_box(start, back, box) for box in world.obstacles)
    # every other direction in the horizontal plane is walled (a concave pocket): sample a fan
    # of rays towards the goal's side
    heading = p["heading_rad"]
    for angle in np.linspace(-0.5 * math.pi, 0.5 * math.pi, 19):
        direction = yaw_matrix(heading + angle) @ np.array([100.0, 0.0, 0.0])
        end = np.asarray(start) + direction
        assert any(segment_hits_box(start, end, box) for box in world.obstacles)


def test_concave_trap_default_geometry():
    world = concave_trap()
    _trap_checks(world)
    assert world.start_m == (0.0, 0.0, 7.0)
    assert world.goal_m == pytest.approx((1.5 + 0.4 + 3.0, 0.0, 7.0))
    assert all(o["type"] == "box" and o["yaw_rad"] == 0.0 for o in world.obstacles)


@pytest.mark.parametrize("seed", range(6))
def test_concave_trap_any_heading(seed):
    _trap_checks(concave_trap(seed, heading_rad=None))


@PROPERTY
@given(
    width=st.floats(2.1, 10.0),
    depth=st.floats(2.1, 10.0),
    thickness=st.floats(0.05, 2.0),
    behind=st.floats(1.0, 10.0),
    heading=st.floats(-math.pi, math.pi),
)
def test_concave_trap_property(width, depth, thickness, behind, heading):
    world = concave_trap(
        width_m=width,
        depth_m=depth,
        thickness_m=thickness,
        goal_distance_m=behind,
        heading_rad=heading,
        start_m=(3.0, -2.0, 5.0),
    )
    _trap_checks(world)
    assert_clear(world, 1.0)


def test_concave_trap_too_narrow_for_the_clearance():
    with pytest.raises(ValueError, match="clearance_m"):
        concave_trap(width_m=1.5)
    world = concave_trap(width_m=1.5, clearance_m=0.7)
    assert_clear(world, 0.7)


# --- the narrow passage ----------------------------------------------------------------------


def _gap(world: World) -> tuple[float, float]:
    """(gap width, gap centre) between the two wall segments, along the wall (m)."""
    left, right = world.obstacles
    l_c, r_c = local(world, left["center_m"]), local(world, right["center_m"])
    l_edge = l_c[1] - 0.5 * left["size_m"][1]
    r_edge = r_c[1] + 0.5 * right["size_m"][1]
    assert l_c[0] == pytest.approx(r_c[0])  # one wall
    assert left["size_m"][0] == pytest.approx(right["size_m"][0])
    return l_edge - r_edge, 0.5 * (l_edge + r_edge)


def test_narrow_passage_default_geometry():
    world = narrow_passage()
    width, centre = _gap(world)
    assert width == pytest.approx(1.4, abs=1e-12)
    assert centre == pytest.approx(0.0, abs=1e-12)
    left, right = world.obstacles
    outer = (left["center_m"][1] + 0.5 * left["size_m"][1]) - (
        right["center_m"][1] - 0.5 * right["size_m"][1]
    )
    assert outer == pytest.approx(10.0)
    # the wall lies between start and goal, across the line
    assert world.start_m[0] < left["center_m"][0] < world.goal_m[0]
    assert not any(segment_hits_box(world.start_m, world.goal_m, o) for o in world.obstacles)
    shifted = [np.add(p, (0.0, 0.71, 0.0)) for p in (world.start_m, world.goal_m)]
    assert segment_hits_box(*shifted, left)


@PROPERTY
@given(
    gap=st.floats(0.1, 5.0),
    length=st.floats(6.0, 30.0),
    offset=st.floats(-2.0, 2.0),
    thickness=st.floats(0.05, 1.0),
    heading=st.floats(-math.pi, math.pi),
)
def test_narrow_passage_gap_has_the_requested_width(gap, length, offset, thickness, heading):
    assume(abs(offset) + 0.5 * gap < 0.5 * length - 1e-6)
    assume(abs(abs(offset) - 0.5 * gap) > 1e-6)  # the line grazing a segment's end
    world = narrow_passage(
        gap_m=gap,
        wall_length_m=length,
        gap_offset_m=offset,
        thickness_m=thickness,
        heading_rad=heading,
    )
    width, centre = _gap(world)
    assert width == pytest.approx(gap, abs=1e-9)
    assert centre == pytest.approx(offset, abs=1e-9)
    assert_clear(world, 1.0)
    # the segment start-goal crosses the wall's plane only through the gap
    hits = any(segment_hits_box(world.start_m, world.goal_m, o) for o in world.obstacles)
    assert hits == (abs(offset) > 0.5 * gap)


def test_narrow_passage_gap_must_fit_the_wall():
    with pytest.raises(ValueError, match="gap_m"):
        narrow_passage(gap_m=10.0, wall_length_m=10.0)
    with pytest.raises(ValueError, match="gap_m"):
        narrow_passage(gap_m=2.0, gap_offset_m=4.5)


# --- the goal near an obstacle ---------------------------------------------------------------


@pytest.mark.parametrize("obstacle", ["cylinder", "sphere"])
@pytest.mark.parametrize("heading", [0.0, 1.0, None])
def test_goal_near_obstacle_geometry(obstacle, heading):
    world = goal_near_obstacle(3, obstacle=obstacle, heading_rad=heading)
    (shape,) = world.obstacles
    assert shape["type"] == obstacle
    r, rho_max = world.params["vehicle_radius_m"], world.params["rho_max_m"]
    d = surface_distance(shape, world.goal_m)
    assert 0.0 < d < r + rho_max
    assert d - r == pytest.approx(0.8)  # rho at the goal is offset_m
    # the obstacle lies beyond the goal, on the way from the start
    ahead = local(world, world.goal_m)[0]
    assert local(world, [*shape["center_m"][:2], world.goal_m[2]])[0] > ahead
    assert_clear(world, 1.0)


@PROPERTY
@given(
    offset=st.floats(0.6, 2.9),
    radius=st.floats(0.1, 5.0),
    obstacle=st.sampled_from(["cylinder", "sphere"]),
    distance=st.floats(5.0, 50.0),
)
def test_goal_near_obstacle_property(offset, radius, obstacle, distance):
    world = goal_near_obstacle(
        offset_m=offset, radius_m=radius, obstacle=obstacle, distance_m=distance
    )
    d = surface_distance(world.obstacles[0], world.goal_m)
    assert 0.0 < d < 0.5 + 3.0
    assert d == pytest.approx(0.5 + offset)
    assert_clear(world, 1.0)


def test_goal_near_obstacle_refuses_a_goal_out_of_reach_or_too_close():
    with pytest.raises(ValueError, match="offset_m"):
        goal_near_obstacle(offset_m=3.0)  # rho = rho_max: no repulsion at the goal
    with pytest.raises(ValueError, match="clearance_m"):
        goal_near_obstacle(offset_m=0.2)  # 0.7 m from the surface < 1.0 m clearance
    with pytest.raises(ValueError, match="obstacle"):
        goal_near_obstacle(obstacle="box")


# --- property tests over the random generators -----------------------------------------------


region_2d = st.tuples(
    st.floats(-50, 50), st.floats(1.0, 40.0), st.floats(-50, 50), st.floats(1.0, 40.0)
).map(lambda t: ((t[0], t[0] + t[1]), (t[2], t[2] + t[3])))
radius_range = st.tuples(st.floats(0.01, 2.0), st.floats(0.0, 2.0)).map(
    lambda t: (t[0], t[0] + t[1])
)


@PROPERTY
@given(
    seed=st.integers(0, 2**32),
    density=st.floats(0.0, 0.5),
    radii=radius_range,
    region=region_2d,
    clearance=st.floats(0.0, 3.0),
    standoff=st.floats(0.0, 5.0),
)
def test_poisson_forest_property(seed, density, radii, region, clearance, standoff):
    kw = dict(
        density_per_m2=density,
        radius_range_m=radii,
        region_m=region,
        clearance_m=clearance,
        standoff_m=standoff,
    )
    world = poisson_forest(seed, **kw)
    assert world == poisson_forest(seed, **kw)
    assert len(world.obstacles) == world.params["n_sampled"] - world.params["n_removed"]
    for o in world.obstacles:
        (x0, x1), (y0, y1) = region
        assert x0 <= o["center_m"][0] <= x1 and y0 <= o["center_m"][1] <= y1
        assert radii[0] <= o["radius_m"] <= radii[1]
    assert_clear(world, clearance)
    assert world.start_m[0] == region[0][0] - standoff
    assert world.goal_m[0] == region[0][1] + standoff


@PROPERTY
@given(
    seed=st.integers(0, 2**32),
    count=st.integers(0, 30),
    radii=radius_range,
    size=st.tuples(st.floats(5, 30), st.floats(5, 30), st.floats(5, 30)),
    clearance=st.floats(0.0, 2.0),
)
def test_random_spheres_property(seed, count, radii, size, clearance):
    region = tuple((0.0, s) for s in size)
    try:
        world = random_spheres(
            seed, count=count, radius_range_m=radii, region_m=region, clearance_m=clearance
        )
    except ValueError as exc:
        assert "no place found" in str(exc)
        return
    assert len(world.obstacles) == count
    assert_clear(world, clearance)
    for o in world.obstacles:
        assert all(lo <= v <= hi for v, (lo, hi) in zip(o["center_m"], region, strict=True))


# --- bad parameters --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "params", "key", "words"),
    [
        (
            "poisson_forest",
            {"density_per_m2": -0.1},
            "density_per_m2",
            ["greater than or equal to 0"],
        ),
        ("poisson_forest", {"density_per_m2": math.nan}, "density_per_m2", ["finite", "nan"]),
        ("poisson_forest", {"density_per_m2": -math.inf}, "density_per_m2", ["finite"]),
        ("poisson_forest", {"density_per_m2": "0.1"}, "density_per_m2", ["number", "'0.1'"]),
        ("poisson_forest", {"density_per_m2": True}, "density_per_m2", ["number", "True"]),
        ("poisson_forest", {"density_per_m2": 1e9}, "density_per_m2", ["more than 100000"]),
        ("poisson_forest", {"density_per_m2": 10**400}, "density_per_m2", ["number"]),
        ("poisson_forest", {"region_m": ((0, 0), (0, 20))}, "region_m[0]", ["empty"]),
        ("poisson_forest", {"region_m": ((0, 20), (5, 1))}, "region_m[1]", ["empty"]),
        ("poisson_forest", {"region_m": ((0, 20),)}, "region_m", ["[[xmin, xmax], [ymin, ymax]]"]),
        ("poisson_forest", {"region_m": []}, "region_m", ["[[xmin, xmax], [ymin, ymax]]"]),
        ("poisson_forest", {"region_m": ((0, 20), (0, "x"))}, "region_m[1][1]", ["number"]),
        # beyond the world's limit (1e6 m), refused by the bound before any area is formed
        ("poisson_forest", {"region_m": ((-1e308, 1e308), (0, 1))}, "region_m[0][0]", ["1e+06"]),
        ("poisson_forest", {"radius_range_m": (0.6, 0.2)}, "radius_range_m", ["reversed"]),
        ("poisson_forest", {"radius_range_m": (0.0, 0.2)}, "radius_range_m[0]", ["greater"]),
        ("poisson_forest", {"radius_range_m": 0.3}, "radius_range_m", ["[low, high]", "0.3"]),
        ("poisson_forest", {"radius_range_m": (0.1, 0.2, 0.3)}, "radius_range_m", ["[low, high]"]),
        ("poisson_forest", {"radius_range_m": {"low": 0.1}}, "radius_range_m", ["[low, high]"]),
        ("poisson_forest", {"clearance_m": -1.0}, "clearance_m", ["greater than or equal to 0"]),
        ("poisson_forest", {"altitude_m": [7.0]}, "altitude_m", ["number"]),
        ("poisson_forest", {"trees": 3}, "trees", ["unknown parameter", "density_per_m2"]),
        ("random_spheres", {"count": -1}, "count", ["greater than or equal to 0"]),
        ("random_spheres", {"count": 2.5}, "count", ["integer"]),
        ("random_spheres", {"count": 2.0}, "count", ["integer"]),
        ("random_spheres", {"count": True}, "count", ["integer"]),
        ("random_spheres", {"count": 10**6}, "count", ["less than or equal to 100000"]),
        ("random_spheres", {"count": "20"}, "count", ["integer"]),
        ("random_spheres", {"region_m": ((0, 20), (0, 20))}, "region_m", ["[zmin, zmax]]"]),
        ("random_spheres", {"region_m": ((0, 20), (0, 20), (3, 3))}, "region_m[2]", ["empty"]),
        ("random_spheres", {"region_m": "box"}, "region_m", ["[[xmin, xmax]"]),
        ("concave_trap", {"width_m": 0.0}, "width_m", ["greater than or equal to 1e-06"]),
        ("concave_trap", {"depth_m": -1.0}, "depth_m", ["greater than or equal to 1e-06"]),
        ("concave_trap", {"start_m": (0, 0)}, "start_m", ["[x, y, z]"]),
        ("concave_trap", {"start_m": (0, 0, math.nan)}, "start_m[2]", ["finite"]),
        ("concave_trap", {"heading_rad": math.inf}, "heading_rad", ["finite"]),
        ("concave_trap", {"heading_rad": 1e3}, "heading_rad", ["less than or equal to 100"]),
        ("concave_trap", {"heading_rad": "north"}, "heading_rad", ["number"]),
        ("narrow_passage", {"gap_m": 0.0}, "gap_m", ["greater than 0"]),
        ("narrow_passage", {"gap_m": 10.0}, "gap_m", ["does not fit"]),
        (
            "narrow_passage",
            {"wall_length_m": -2.0},
            "wall_length_m",
            ["greater than or equal to 1e-06"],
        ),
        ("goal_near_obstacle", {"radius_m": 0.0}, "radius_m", ["greater than or equal to 1e-06"]),
        ("goal_near_obstacle", {"offset_m": -0.1}, "offset_m", ["greater than 0"]),
        ("goal_near_obstacle", {"offset_m": 3.0}, "offset_m", ["rho_max_m = 3.0 m"]),
        ("goal_near_obstacle", {"obstacle": "box"}, "obstacle", ["'cylinder' or 'sphere'", "box"]),
    ],
)
def test_bad_parameters_are_input_errors_naming_generator_and_key(name, params, key, words):
    with pytest.raises(InputError) as info:
        generate(name, 0, **params)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.where == f"generator '{name}'"
    assert err.key == key, err.message
    for word in words:
        assert word in err.problem, err.message
    assert str(err) == f"generator '{name}': key '{key}': {err.problem}"
    assert "\n" not in str(err)


def test_geometry_refusal_names_the_nearest_surface():
    """A 1.5 m pocket puts the start 0.75 m from both arms: the first arm (obstacle 1) is named,
    with the distance the geometry gives."""
    with pytest.raises(
        InputError,
        match=r"start \(0, 0, 7\) m 0.75 m from the surface of "
        r"obstacle 1 \(box\), less than clearance_m = 1.0 m",
    ):
        concave_trap(width_m=1.5)
    with pytest.raises(InputError, match=r"goal \(10, 0, 7\) m 0.7 m .* obstacle 0 \(cylinder\)"):
        goal_near_obstacle(offset_m=0.2)


def test_several_problems_are_counted():
    with pytest.raises(InputError) as info:
        generate("concave_trap", 0, width_m=-1.0, depth_m="deep", thickness_m=math.nan)
    assert info.value.key == "width_m"
    assert info.value.problem.endswith("(and 2 more problems)")
    # a list of the wrong shape is one problem, however many of its items are missing
    with pytest.raises(InputError) as info:
        generate("random_spheres", 0, region_m=[])
    assert info.value.problem == "expected [[xmin, xmax], [ymin, ymax], [zmin, zmax]] (m), got []"
    with pytest.raises(InputError) as info:
        generate("random_spheres", 0, region_m=[], count=-1)
    assert info.value.key == "count" and info.value.problem.endswith("(and 1 more problem)")


def test_a_long_bad_value_is_shortened_in_the_message():
    with pytest.raises(InputError) as info:
        generate("random_spheres", 0, count=list(range(1000)))
    assert info.value.key == "count"
    assert len(info.value.message) < 200 and info.value.message.endswith("...)")


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_numpy_numbers_give_the_same_world_as_python_numbers(name):
    defaults = PARAMETERS[name]().model_dump()
    numbers = {k: v for k, v in defaults.items() if type(v) in (int, float)}
    # np.float32 where it holds the value exactly (not a float subclass, unlike np.float64)
    as_numpy = {
        k: np.int64(v)
        if type(v) is int
        else np.float32(v)
        if float(np.float32(v)) == v
        else np.float64(v)
        for k, v in numbers.items()
    }
    assert any(type(v) is np.float32 for v in as_numpy.values())
    world = generate(name, np.int64(3), **{**as_numpy, **SEEDED[name]})
    assert world == generate(name, 3, **SEEDED[name])
    assert type(world.seed) is int and all(type(v) is float for v in world.start_m)
    assert all(type(world.params[k]) is type(v) for k, v in numbers.items())


@pytest.mark.parametrize("name", ["concave_trap", "narrow_passage", "goal_near_obstacle"])
def test_random_heading_is_drawn_from_the_seed_like_none(name):
    for seed in range(3):
        drawn = generate(name, seed, heading_rad="random")
        assert drawn == generate(name, seed, heading_rad=None)
        assert -math.pi <= drawn.params["heading_rad"] < math.pi
    assert generate(name, 0, heading_rad="random") != generate(name, 1, heading_rad="random")


# --- parameter models and their documentation ------------------------------------------------


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_model_fields_are_the_keyword_arguments_with_the_same_defaults(name):
    signature = inspect.signature(GENERATORS[name])
    keywords = {
        p.name: p.default
        for p in signature.parameters.values()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    }
    model = PARAMETERS[name]
    assert list(model.model_fields) == list(keywords)
    defaults = model().model_dump()
    for key, default in keywords.items():
        assert defaults[key] == default, key
    params = generate(name, 0).params  # what the generator used, without arguments
    assert {k: params[k] for k in defaults} == defaults


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_describe_lists_every_parameter_with_its_default_and_unit(name):
    text = describe_generator(name)
    assert text.startswith(f"{name}: {PARAMETERS[name].summary}\n")
    keywords = {
        p.name: p.default
        for p in inspect.signature(GENERATORS[name]).parameters.values()
        if p.kind is inspect.Parameter.KEYWORD_ONLY
    }
    docs = parameter_docs(name)
    assert [d.key for d in docs] == list(keywords)
    for doc in docs:
        # the default is printed as TOML that reads back as the signature's default
        value = tomllib.loads(f"v = {doc.default}")["v"]
        expected = keywords[doc.key]
        if isinstance(expected, tuple):
            value = json_tuples(value)
        assert value == expected, doc
        unit = doc.key.rsplit("_", 1)[-1] if doc.key != "density_per_m2" else "1/m^2"
        if doc.key in ("count", "obstacle"):
            assert doc.unit == ""
        else:
            assert doc.unit == unit, doc
        assert doc.meaning and doc.accepts
        line = f"  {doc.key} = {doc.default}" + (f"  ({doc.unit})" if doc.unit else "")
        assert line + "\n" in text
        assert f"      {doc.meaning}; accepts {doc.accepts}\n" in text


def json_tuples(value):
    """Lists as tuples, nested."""
    return tuple(json_tuples(v) for v in value) if isinstance(value, list) else value


def test_described_bounds_are_the_enforced_ones():
    """The bounds printed for scalar parameters are what the models refuse just past them."""
    checked = 0
    for name in GENERATORS:
        for doc in parameter_docs(name):
            cases = ((">= 0", 0.0, -1e-12), ("> 0", 1e-12, 0.0), (">= 1e-06", 1e-6, 0.99e-6))
            for bound, inside, outside in cases:
                if doc.accepts.split(", ")[0] == bound:
                    checked += 1
                    with pytest.raises(InputError) as info:
                        generate(name, 0, **{doc.key: outside})
                    assert info.value.key == doc.key
                    try:
                        generate(name, 0, **{doc.key: inside})
                    except InputError as exc:  # a geometric refusal, not a bound
                        assert exc.key != doc.key or "greater" not in exc.problem
    assert checked >= 15


def test_summaries_are_whole_sentences():
    for name in GENERATORS:
        text = summary(name)
        assert text == PARAMETERS[name].summary
        assert text[0].isupper() and text.endswith(".") and "\n" not in text and "``" not in text


def test_unknown_generator_and_bad_seed():
    with pytest.raises(ValueError, match="no such generator; known: concave_trap"):
        generate("maze")
    with pytest.raises(ValueError, match="seed"):
        generate("poisson_forest", -1)
    with pytest.raises(ValueError, match="seed"):
        generate("random_spheres", 1.5)  # type: ignore[arg-type]


@PROPERTY
@given(
    name=st.sampled_from(sorted(GENERATORS)),
    key=st.sampled_from(
        [
            "density_per_m2",
            "radius_range_m",
            "region_m",
            "count",
            "width_m",
            "gap_m",
            "offset_m",
            "radius_m",
            "clearance_m",
            "heading_rad",
            "thickness_m",
            "start_m",
            "obstacle",
        ]
    ),
    value=st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(-10, 10),
        st.integers(-(2**80), 2**80),
        st.tuples(st.floats(-5, 5), st.floats(-5, 5)),
        st.tuples(*(st.tuples(st.floats(-5, 30), st.floats(-5, 30)),) * 3),
        st.lists(st.floats(-1e308, 1e308), max_size=4),
        st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
        st.booleans(),
        st.none(),
        st.text(max_size=3),
        st.sampled_from(["random", "sphere", "1.0", ""]),
    ),
)
def test_any_parameter_gives_a_world_or_a_value_error(name, key, value):
    try:
        world = generate(name, 1, **{key: value})
    except InputError as exc:
        assert exc.where == f"generator '{name}'"
        assert exc.key == key or (exc.key or "").startswith(f"{key}[") or exc.key is None
        assert "\n" not in str(exc)
        return
    assert_clear(world, world.params["clearance_m"])


# --- scenario dicts --------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_scenario_dict_round_trips_through_toml(name):
    world = generate(name, 5, **SEEDED[name])
    scenario = world_to_scenario_dict(world, duration_s=30.0)
    assert set(scenario) == {"name", "description", "duration_s", "start", "goal", "obstacles"}
    assert scenario["duration_s"] == 30.0
    assert scenario["start"]["position_m"] == list(world.start_m)
    assert scenario["goal"]["position_m"] == list(world.goal_m)
    assert scenario["obstacles"] == world.obstacles
    assert scenario["obstacles"] is not world.obstacles
    assert_plain(scenario)
    assert tomllib.loads(toml_writer.dumps(scenario)) == scenario


def test_scenario_faces_the_goal():
    world = concave_trap(heading_rad=2.0)
    scenario = world_to_scenario_dict(world)
    assert scenario["start"]["yaw_rad"] == pytest.approx(2.0)
    assert scenario["goal"]["yaw_rad"] == pytest.approx(2.0)
    assert scenario["name"] == "concave_trap-seed0"
    assert scenario["duration_s"] == 60.0


def test_empty_world_round_trips():
    scenario = world_to_scenario_dict(poisson_forest(0, density_per_m2=0.0))
    assert scenario["obstacles"] == []
    assert tomllib.loads(toml_writer.dumps(scenario)) == scenario


def test_scenario_duration_checked():
    with pytest.raises(ValueError, match="duration_s"):
        world_to_scenario_dict(narrow_passage(), duration_s=0.0)


@pytest.mark.parametrize(
    ("name", "params"),
    [
        ("poisson_forest", {}),
        ("random_spheres", {"count": 5}),
        ("goal_near_obstacle", {"obstacle": "sphere"}),
        ("goal_near_obstacle", {}),
    ],
)
def test_sphere_and_cylinder_worlds_load_as_scenarios(tmp_path, name, params):
    """Worlds of spheres and vertical cylinders are valid scenarios for the loader as well."""
    import quadfield

    path = tmp_path / f"{name}.toml"
    path.write_text(toml_writer.dumps(world_to_scenario_dict(generate(name, 1, **params))))
    scenario = quadfield.load_scenario(str(path))
    assert len(scenario.obstacles) == len(generate(name, 1, **params).obstacles)


def test_box_worlds_load_as_scenarios(tmp_path):
    """The trap and the passage (boxes) are valid scenarios too."""
    import quadfield

    for world in (concave_trap(heading_rad=0.5), narrow_passage(gap_offset_m=1.0)):
        path = tmp_path / f"{world.name}.toml"
        path.write_text(toml_writer.dumps(world_to_scenario_dict(world)))
        scenario = quadfield.load_scenario(str(path))
        assert [o.type for o in scenario.obstacles] == ["box"] * len(world.obstacles)


def test_registry_lists_every_generator():
    assert set(GENERATORS) == {
        "poisson_forest",
        "random_spheres",
        "concave_trap",
        "narrow_passage",
        "goal_near_obstacle",
    }
    assert all(callable(f) for f in GENERATORS.values())
    assert generators.DEFAULT_CLEARANCE_M == 1.0
