"""The laser on the ``mujoco`` plant: its rays cast by MuJoCo (``mj_multiRay``), its
measurement, estimate and log the compiled scanner's.

MuJoCo's ray casting is checked against ``world.shapes`` (the exact casts of design §9.3) on
random worlds of every obstacle kind, random poses and random attitudes; the closed loop on
MuJoCo against the same sampled loop on eq. (4) with the compiled world's rays; the log against
independent casts from its own poses; the noise against the run's seed.

Where the two casts may differ: a ray that grazes a surface (tangent to it: hit or miss is a
question of the last bit, and a near-tangent range is ill-conditioned) and a hit at the cutoff
itself. Both have measure zero on random rays; the comparisons below allow them only where the
geometry shows the ray is such a one. From inside an obstacle MuJoCo sees nothing of that
geom, where ``world.shapes`` reports 0 for every ray (design §10.2): the plant keeps the
latter, so the estimate is the same on every plant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadfield
from quadfield.model.frames import attitude_trig
from quadfield.physics.mujoco_plant import MujocoPlant
from quadfield.sensors.laser import cast_rays, ray_directions_B
from quadfield.sim import signals as G
from quadfield.sim.sampled import simulate_sampled
from quadfield.world.shapes import (
    BOX,
    CAPSULE,
    CYLINDER,
    HALFSPACE,
    SPHERE,
    nearest,
    row_for_box,
    row_for_capsule,
    row_for_cylinder,
    row_for_halfspace,
    row_for_sphere,
    world_from_shapes,
)

mujoco = pytest.importorskip("mujoco")

KINDS = ("sphere", "cylinder", "infinite_cylinder", "box", "halfspace", "capsule")
RANGE_TOL_M = 1e-9
"""Agreement of two exact casts of the same ray (observed: 1e-12 m and below)."""
GRAZING_COS = 1e-6
"""|n . d| below which a ray counts as grazing the surface it meets."""
DIRS_B = ray_directions_B(24, 12, 2 * math.pi, math.pi)
SEEDS = st.integers(0, 2**32 - 1)


@pytest.fixture(scope="module")
def vp():
    return quadfield.load_scenario("report-sim1")._vehicle


def rot(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_WB = Rz(psi) Ry(theta) Rx(phi), from the elementary rotations."""
    c, s = math.cos, math.sin
    Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def unit(rng: np.random.Generator) -> np.ndarray:
    u = rng.normal(size=3)
    return u / np.linalg.norm(u)


def random_obstacle(kind: str, rng: np.random.Generator) -> tuple[int, np.ndarray]:
    """One obstacle of ``kind`` with random placement and size, near the origin (m)."""
    c = rng.uniform(-3, 3, 3)
    if kind == "sphere":
        return row_for_sphere(c, rng.uniform(0.2, 2.0))
    if kind == "cylinder":
        return row_for_cylinder(c, unit(rng), rng.uniform(0.2, 1.5), rng.uniform(0.2, 3.0))
    if kind == "infinite_cylinder":
        return row_for_cylinder(c, unit(rng), rng.uniform(0.2, 1.5))
    if kind == "box":
        return row_for_box(c, rng.uniform(0.2, 2.0, 3), rot(*rng.uniform(-3, 3, 3)))
    if kind == "halfspace":
        return row_for_halfspace(c, unit(rng))
    return row_for_capsule(c, c + rng.uniform(-2, 2, 3), rng.uniform(0.2, 1.0))


def interior_point(kind: int, row: np.ndarray) -> np.ndarray:
    """A point (m) inside an obstacle: its centre (a capsule's first end), or one metre behind
    a half-space's plane."""
    return row[0:3] - row[3:6] if kind == HALFSPACE else row[0:3].copy()


def both_casts(plant, kinds, data, origin, att, cutoff) -> tuple[np.ndarray, np.ndarray]:
    """(MuJoCo's true ranges, world.shapes' true ranges) (m) of DIRS_B from the pose."""
    tr = attitude_trig(*att)
    theirs, ours = np.full(len(DIRS_B), -1.0), np.full(len(DIRS_B), -1.0)
    plant.cast_rays(*origin, tr, DIRS_B, cutoff, theirs)
    cast_rays(*origin, tr, DIRS_B, kinds, data, cutoff, ours)
    return theirs, ours


def assert_same_casts(kinds, data, origin, att, cutoff, theirs, ours) -> int:
    """Every ray agrees to RANGE_TOL_M (inf included) unless it grazes the surface it meets
    or meets it at the cutoff; returns the number of rays that hit."""
    dirs_W = DIRS_B @ rot(*att).T
    with np.errstate(invalid="ignore"):  # inf - inf where both miss
        differ = ~((theirs == ours) | (np.abs(theirs - ours) <= RANGE_TOL_M))
    for j in np.flatnonzero(differ):
        t = ours[j] if math.isfinite(ours[j]) else theirs[j]
        assert math.isfinite(t), (j, theirs[j], ours[j])
        hit = origin + t * dirs_W[j]
        _, d, gx, gy, gz = nearest(kinds, data, *hit)
        cos = abs(gx * dirs_W[j, 0] + gy * dirs_W[j, 1] + gz * dirs_W[j, 2])
        assert abs(d) < 1e-7, (j, d)  # the disagreeing ray's hit lies on a surface
        assert cos < GRAZING_COS or abs(t - cutoff) < RANGE_TOL_M, (j, theirs[j], ours[j], cos)
    return int(np.isfinite(ours).sum())


@pytest.mark.parametrize("kind", KINDS)
@settings(max_examples=40, deadline=None)
@given(seed=SEEDS)
def test_mujoco_rays_equal_the_world_casts_for_every_obstacle_kind(vp, kind, seed):
    """One random obstacle of each kind, a 24 x 12 block turned by a random attitude from a
    random point outside it, a random cutoff: MuJoCo's ranges are world.shapes' to 1e-9 m, and
    both miss the same rays (inf)."""
    rng = np.random.default_rng(seed)
    kinds, data = world_from_shapes([random_obstacle(kind, rng)])
    plant = MujocoPlant(vp, kinds, data, 1e-3, 0.3)
    for _ in range(5):
        origin = rng.uniform(-6, 6, 3)
        if nearest(kinds, data, *origin)[1] <= 1e-6:
            continue
        att = (*rng.uniform(-1.4, 1.4, 2), rng.uniform(-math.pi, math.pi))
        cutoff = float(rng.uniform(0.5, 20.0))
        theirs, ours = both_casts(plant, kinds, data, origin, att, cutoff)
        assert_same_casts(kinds, data, origin, att, cutoff, theirs, ours)
        assert np.all((ours >= 0) & ((ours <= cutoff) | np.isinf(ours)))
        # a ray aimed at a point inside the obstacle hits it, no nearer than its distance and
        # no farther than that point
        inner = interior_point(kinds[0], data[0])
        span = float(np.linalg.norm(inner - origin))
        toward = ((inner - origin) / span)[None, :]
        theirs, ours = np.zeros(1), np.zeros(1)
        level = attitude_trig(0.0, 0.0, 0.0)
        plant.cast_rays(*origin, level, toward, span + 1.0, theirs)
        cast_rays(*origin, level, toward, kinds, data, span + 1.0, ours)
        d = nearest(kinds, data, *origin)[1]
        assert d - RANGE_TOL_M <= theirs[0] <= span + RANGE_TOL_M, (d, theirs[0], span)
        assert theirs[0] == pytest.approx(ours[0], abs=RANGE_TOL_M)


@settings(max_examples=30, deadline=None)
@given(seed=SEEDS)
def test_mujoco_rays_see_the_first_of_several_obstacles(vp, seed):
    """Worlds of 2 to 6 obstacles of random kinds: MuJoCo's nearest geom along each ray is the
    world's first hit; over the examples most rays hit something."""
    rng = np.random.default_rng(seed)
    chosen = rng.choice(len(KINDS), size=rng.integers(2, 7))
    kinds, data = world_from_shapes([random_obstacle(KINDS[i], rng) for i in chosen])
    plant = MujocoPlant(vp, kinds, data, 1e-3, 0.3)
    for _ in range(4):
        origin = rng.uniform(-5, 5, 3)
        if nearest(kinds, data, *origin)[1] <= 1e-6:
            continue
        att = (*rng.uniform(-1.4, 1.4, 2), rng.uniform(-math.pi, math.pi))
        theirs, ours = both_casts(plant, kinds, data, origin, att, 30.0)
        assert_same_casts(kinds, data, origin, att, 30.0, theirs, ours)


def test_a_fixed_world_of_every_kind_is_mostly_hit(vp):
    """The comparison is not vacuous: from points around a world of every kind most rays hit,
    and every one of them agrees."""
    rng = np.random.default_rng(2)
    kinds, data = world_from_shapes([random_obstacle(k, rng) for k in KINDS])
    assert sorted(set(kinds.tolist())) == sorted({SPHERE, CYLINDER, BOX, HALFSPACE, CAPSULE})
    plant = MujocoPlant(vp, kinds, data, 1e-3, 0.3)
    hits = total = 0
    while total < 20 * len(DIRS_B):
        origin = rng.uniform(-4, 4, 3)
        if nearest(kinds, data, *origin)[1] <= 1e-6:
            continue
        att = (*rng.uniform(-1.4, 1.4, 2), rng.uniform(-math.pi, math.pi))
        theirs, ours = both_casts(plant, kinds, data, origin, att, 50.0)
        hits += assert_same_casts(kinds, data, origin, att, 50.0, theirs, ours)
        total += len(DIRS_B)
    assert hits > 0.5 * total, (hits, total)


@pytest.mark.parametrize("kind", KINDS)
def test_from_inside_an_obstacle_every_ray_reads_zero_on_both(vp, kind):
    """Inside (or on) an obstacle the world's casts read 0 for every ray (design §10.2); MuJoCo
    would see nothing of that geom from inside, and the plant keeps the world's reading."""
    rng = np.random.default_rng(9)
    kinds, data = world_from_shapes([random_obstacle(kind, rng)])
    plant = MujocoPlant(vp, kinds, data, 1e-3, 0.3)
    inside = 0
    while inside < 5:
        origin = rng.uniform(-4, 4, 3)
        if nearest(kinds, data, *origin)[1] > 0.0:
            continue
        inside += 1
        theirs, ours = both_casts(plant, kinds, data, origin, (0.1, -0.2, 0.3), 10.0)
        assert np.all(ours == 0.0) and np.all(theirs == 0.0)
    # one step out, MuJoCo's own answer again: a finite, positive first hit somewhere
    _, d, gx, gy, gz = nearest(kinds, data, *origin)
    outside = origin + (0.05 - d) * np.array([gx, gy, gz])
    theirs, ours = both_casts(plant, kinds, data, outside, (0.1, -0.2, 0.3), 10.0)
    assert np.all(theirs > 0.0) and np.isfinite(theirs).any()


# ---------------------------------------------------------------------------------------------
# the closed loop, the log and the seed


LASER_SIM1 = {
    "ring": ['sensing="laser"'],
    "authors": ['sensing="laser"', 'laser.preset="authors"'],
}


@pytest.mark.parametrize("laser", sorted(LASER_SIM1))
def test_laser_sim1_on_mujoco_follows_the_sampled_loop_on_eq4(laser):
    """Sim 1 with the laser (the 360-ray ring, and the authors' noisy 45 x 90 block), 60 s,
    the controller sampled at 1 kHz on both engines, the same seed.

    Bound: with exact sensing the engines agree to 1e-8 m (test_mujoco_plant; rounding grown
    by the loop). The laser adds, per scan, the two ray casts' difference (<= 1e-9 m per ray,
    above) to the held estimate, which is one ray's range: at the same pose rho_est differs by
    at most that, and a pose 1e-8 m apart moves a non-grazing range by about as much. So the
    paths agree to 1e-8 m and the estimates to 1e-8 + 1e-9 m, with every scan's no-return
    pattern the same (the noise draws are then the same, in the same order). Observed:
    4e-14 m (paths), 2e-14 m (estimates), 5e-12 m (logged ranges)."""
    sc = quadfield.load_scenario("report-sim1", LASER_SIM1[laser])
    on_model = simulate_sampled(sc, 1e-3, "model")
    on_mujoco = simulate_sampled(sc, 1e-3, "mujoco")
    assert on_mujoco.metrics["status"] == on_model.metrics["status"] == "completed"
    assert on_mujoco.rows.shape == on_model.rows.shape
    np.testing.assert_allclose(on_mujoco.position_m, on_model.position_m, rtol=0, atol=1e-8)
    est_a, est_b = on_model.rows[:, G.COL_RHO_EST], on_mujoco.rows[:, G.COL_RHO_EST]
    assert np.array_equal(np.isfinite(est_a), np.isfinite(est_b))
    assert np.isfinite(est_a).mean() > 0.5  # the obstacles are in view most of the run
    np.testing.assert_allclose(est_b, est_a, rtol=0, atol=1.1e-8)
    ra, rb = on_model.scans.ranges, on_mujoco.scans.ranges
    assert ra.shape == rb.shape and np.array_equal(np.isfinite(ra), np.isfinite(rb))
    np.testing.assert_allclose(rb, ra, rtol=0, atol=1.1e-8)


def test_the_scan_log_of_a_mujoco_run_holds_its_own_casts():
    """10 s at 10 Hz is 101 scans; keep_scans = 20 keeps every 6th (ceil(101 / 20)): 17
    scans at 0, 0.6, ..., 9.6 s. Each logged pose is the trajectory's at that time, and each
    logged range (noise off) is MuJoCo's own mj_ray and world.shapes' cast of that ray from the
    logged pose, with the rays turned by a rotation built here."""
    sc = quadfield.load_scenario(
        "report-sim1", ['sensing="laser"', "duration_s=10", "laser.keep_scans=20"]
    )
    result = quadfield.simulate(sc, "mujoco")
    log = result.scans
    np.testing.assert_allclose(log.t, 0.6 * np.arange(17), rtol=0, atol=1e-12)
    assert log.ranges.shape == (17, 360) and log.pose.shape == (17, 6)
    rows = np.rint(log.t / sc.output_dt_s).astype(int)
    np.testing.assert_array_equal(log.pose[:, :3], result.position_m[rows])
    np.testing.assert_array_equal(
        log.pose[:, 3:], result.rows[rows][:, [G.COL_STATE + i for i in (3, 4, 5)]]
    )
    plant = MujocoPlant(sc._vehicle, *obstacle_world(sc), sc.dt_s, sc.navigation.radius_m)
    kinds, data = obstacle_world(sc)
    m, d = plant.model, plant.data
    geomid = np.zeros(1, dtype=np.int32)
    hits = 0
    for i in range(len(log.t)):
        o = log.pose[i, :3]
        dirs_W = log.dirs_B @ rot(*log.pose[i, 3:]).T
        for j in range(0, 360, 3):
            u = np.ascontiguousarray(dirs_W[j])
            t_mj = mujoco.mj_ray(m, d, o, u, None, 1, plant.body, geomid, None)
            t_mj = math.inf if t_mj < 0 or t_mj > sc.laser.max_range_m else t_mj
            t_w = cast_ray_world(kinds, data, o, u, sc.laser.max_range_m)
            r = log.ranges[i, j]
            if math.isfinite(r):
                hits += 1
                assert r == pytest.approx(t_mj, abs=RANGE_TOL_M)
                assert r == pytest.approx(t_w, abs=RANGE_TOL_M)
            else:
                assert math.isinf(t_mj) and math.isinf(t_w)
    assert hits > 200


def obstacle_world(sc) -> tuple[np.ndarray, np.ndarray]:
    from quadfield.scenario.checks import obstacle_arrays

    return obstacle_arrays(sc)


def cast_ray_world(kinds, data, o, u, max_range) -> float:
    from quadfield.world.shapes import cast_ray

    return cast_ray(kinds, data, *o, *u, max_range)[0]


NOISY = ['sensing="laser"', "duration_s=5", "laser.noise_std_m=0.02",
         "laser.dropout_probability=0.1"]  # fmt: skip


def test_a_seed_reproduces_a_noisy_mujoco_run_and_draws_as_the_model_plant_does():
    """The same laser.seed gives the same run bit for bit; another seed another one. The first
    scan (t = 0, the same pose on both engines) is the model plant's: the same draws in the
    same order on the same true ranges. Over the run the measured minus MuJoCo's true range
    has the set deviation (within 4 standard errors) and the dropouts the set fraction."""
    sc = quadfield.load_scenario("report-sim1", [*NOISY, "laser.seed=11"])
    a = simulate_sampled(sc, 1e-3, "mujoco")
    b = simulate_sampled(sc, 1e-3, "mujoco")
    np.testing.assert_array_equal(a.rows, b.rows)
    np.testing.assert_array_equal(a.scans.ranges, b.scans.ranges)
    other = simulate_sampled(
        quadfield.load_scenario("report-sim1", [*NOISY, "laser.seed=12"]), 1e-3, "mujoco"
    )
    assert not np.array_equal(other.scans.ranges[0], a.scans.ranges[0])
    on_model = simulate_sampled(sc, 1e-3, "model")
    first_a, first_m = a.scans.ranges[0], on_model.scans.ranges[0]
    assert np.array_equal(np.isfinite(first_a), np.isfinite(first_m))
    np.testing.assert_allclose(first_a, first_m, rtol=0, atol=RANGE_TOL_M)
    # the measurement model on MuJoCo's casts: residuals and dropouts over every logged scan
    kinds, data = obstacle_world(sc)
    plant = MujocoPlant(sc._vehicle, kinds, data, sc.dt_s, sc.navigation.radius_m)
    cutoff = sc.laser.max_range_m + 6 * sc.laser.noise_std_m
    residuals, seen, dropped = [], 0, 0
    for i in range(len(a.scans.t)):
        true = np.zeros(360)
        plant.cast_rays(*a.scans.pose[i, :3], attitude_trig(*a.scans.pose[i, 3:]),
                        a.scans.dirs_B, cutoff, true)  # fmt: skip
        inner = true < sc.laser.max_range_m - 0.2  # far from the range cut: only dropouts lose it
        seen += int(inner.sum())
        dropped += int(np.isinf(a.scans.ranges[i][inner]).sum())
        keep = inner & np.isfinite(a.scans.ranges[i])
        residuals.append(a.scans.ranges[i][keep] - true[keep])
    res = np.concatenate(residuals)
    assert len(res) > 1000
    assert abs(res.mean()) < 4 * 0.02 / math.sqrt(len(res))
    assert abs(res.std() - 0.02) < 4 * 0.02 / math.sqrt(2 * len(res))
    p = dropped / seen
    assert abs(p - 0.1) < 4 * math.sqrt(0.1 * 0.9 / seen)
