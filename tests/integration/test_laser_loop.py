"""Laser sensing in the closed loop (sensing = "laser"): the report runs flown on scans.

Independent truth used here: the exact runs (sensing = "exact"); ray casting of the report
worlds (vertical cylinders, a sphere) written here in numpy from the quadratic; rotations from
elementary matrices; the obstacle distance kernels for the logged hit points.

Tolerance of the fine-scan runs against the exact runs (a first-order error budget, computed
for each run from the exact run's own signals):

- Range. The nearest return overestimates rho_real: every hit lies on a surface, so it is
  never nearer than the nearest surface point, and the ray closest to the true direction u
  (at most alpha away) returns at most T(alpha), the range of a ray alpha off u. For a
  sphere of radius a at centre distance D, T = D cos(alpha) - sqrt(a^2 - D^2 sin^2(alpha))
  (about rho_real (1 + D alpha^2 / (2 a)); for a flat wall rho_real / cos(alpha), the
  r_obs (1 / cos(pi/N) - 1) of a ring); for a vertical cylinder the same in the horizontal
  plane, divided by cos(alpha) for the elevation. alpha is pi/N plus the ring's tilt out of
  the horizontal plane (asin |u . b_z|) for a ring of N rays, and half the azimuth plus half
  the elevation spacing for a block (a path to the nearest ray along a meridian and then a
  parallel).
- Direction. The chosen ray returned at most T, which bounds its angle gamma from u (the
  triangle vehicle, hit point, centre); the repulsion's direction is off by 2 sin(gamma/2).
- Hold. The scan is taken at the start of each step and held over its four RK4 stages, a
  force error of about |dF/dt| dt/2.

The force error |dF| <= |F| 2 sin(gamma/2) + |F(rho) - F(rho + d_rho)| + hold drives each
axis of the obstacle-free closed loop 1/(s^4 + k_jerk s^3 + k_acc s^2 + k_vel s + k_a), so the
position error is at most max|h| * integral |dF| dt (h its impulse response; the repulsion's
own stiffness is left out, a first-order budget). That is the tolerance asserted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

import quadfield
from quadfield.model.frames import attitude_trig
from quadfield.sensors.laser import nearest_return, ray_directions_B, scan
from quadfield.sim.compile import compile_run, laser_sensor
from quadfield.sim.stages import ExactSensor, FieldPlanner, LaserSensor, TrackingPlanner
from quadfield.world.obstacles import distance_to, world_arrays

REPORT_SIMS = ["report-sim1", "report-sim2", "report-sim3"]
LASER = 'sensing="laser"'
AUTHORS = [LASER, 'laser.preset="authors"']


def block(h: int, v: int, vfov: float = math.pi) -> list[str]:
    return [
        'laser.pattern="block"',
        f"laser.horizontal_rays={h}",
        f"laser.vertical_rays={v}",
        f"laser.vertical_fov_rad={vfov!r}",
    ]


# the fine scans of (a): run length (s, past the closest approach) and scanner
FINE = {
    "report-sim1": (12.0, ["laser.horizontal_rays=720"]),
    "report-sim2": (10.0, block(90, 46)),
    "report-sim3": (4.0, block(90, 46)),
}


# ---------------------------------------------------------------------------------------------
# independent geometry


def rot(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_WB = Rz(psi) Ry(theta) Rx(phi) from the elementary rotations."""
    c, s = math.cos, math.sin
    Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


@dataclass(frozen=True)
class Obs:
    kind: str  # "sphere" or "cylinder" (infinite, vertical)
    centre: np.ndarray  # (3,); for a cylinder z is unused
    radius: float


def report_obstacles(scenario) -> list[Obs]:
    out = []
    for o in scenario.obstacles:
        if o.type == "sphere":
            out.append(Obs("sphere", np.array(o.center_m, float), o.radius_m))
        else:
            assert o.type == "cylinder" and len(o.center_m) == 2 and o.length_m is None
            assert tuple(o.axis) == (0.0, 0.0, 1.0)
            out.append(Obs("cylinder", np.array([*o.center_m, 0.0]), o.radius_m))
    return out


def cast(o: np.ndarray, dirs_W: np.ndarray, obstacles: list[Obs], max_range: float):
    """First hit of each ray o + t d (unit d) from the quadratics: (ranges (n,), grazing (n,)),
    grazing marking rays whose discriminant is within rounding of zero."""
    best = np.full(dirs_W.shape[0], np.inf)
    grazing = np.zeros(dirs_W.shape[0], bool)
    for ob in obstacles:
        if ob.kind == "sphere":
            w = ob.centre - o
            v, a = dirs_W, np.ones(dirs_W.shape[0])
        else:
            w = np.array([ob.centre[0] - o[0], ob.centre[1] - o[1], 0.0])
            v = dirs_W * [1.0, 1.0, 0.0]
            a = np.einsum("ij,ij->i", v, v)
        b = v @ w
        c = float(w @ w) - ob.radius**2
        assert c > 0.0, "the vehicle is inside an obstacle"
        disc = b * b - a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where((disc >= 0) & (b > 0) & (a > 0), (b - np.sqrt(disc)) / a, np.inf)
        grazing |= np.abs(disc) <= 1e-9 * np.maximum(b * b, 1e-300)
        best = np.minimum(best, t)
    best[best > max_range] = np.inf
    return best, grazing


def nearest_surface(p: np.ndarray, obstacles: list[Obs]):
    """Per point (n, 3) the nearest obstacle's rho_real, D (distance to its centre or axis),
    a (radius), u (unit vector towards its nearest surface point) and whether it is a
    cylinder, and the distance to the second nearest obstacle (inf with one obstacle)."""
    n = p.shape[0]
    dists, Ds, us = [], [], []
    for ob in obstacles:
        w = ob.centre - p
        if ob.kind == "cylinder":
            w[:, 2] = 0.0
        D = np.linalg.norm(w, axis=1)
        dists.append(D - ob.radius)
        Ds.append(D)
        us.append(w / D[:, None])
    dists = np.array(dists)
    order = np.argsort(dists, axis=0)
    k, rows = order[0], np.arange(n)
    second = dists[order[1], rows] if len(obstacles) > 1 else np.full(n, np.inf)
    radii = np.array([ob.radius for ob in obstacles])
    cyl = np.array([ob.kind == "cylinder" for ob in obstacles])
    return dists[k, rows], np.array(Ds)[k, rows], radii[k], np.array(us)[k, rows], cyl[k], second


def range_and_angle_bounds(rho_real, D, a, alpha, kinds_cyl):
    """T: the largest range of a ray within alpha of u; gamma: the largest angle from u of a
    ray returning at most T (see the module docstring)."""
    alpha = np.asarray(alpha, float)
    s = D * np.cos(alpha) - np.sqrt(np.maximum(a * a - (D * np.sin(alpha)) ** 2, 0.0))
    misses = D * np.sin(alpha) > a
    T = np.where(kinds_cyl, s / np.cos(alpha), s)
    T = np.where(misses, np.inf, T)
    with np.errstate(invalid="ignore"):
        cos_beta = np.clip((T * T + D * D - a * a) / (2 * T * D), -1, 1)
        cos_e = np.where(kinds_cyl, np.clip(rho_real / T, -1, 1), 1.0)
    gamma = np.where(misses, math.pi, np.arccos(cos_beta * cos_e))
    return T, gamma


def alpha_of(scanner: dict, u: np.ndarray, att: np.ndarray) -> np.ndarray:
    """Angle (rad) from u to the nearest ray of the scanner, an upper bound (see docstring)."""
    if scanner["pattern"] == "ring":
        bz = np.array([rot(*x)[:, 2] for x in att])
        tilt = np.arcsin(np.clip(np.abs(np.einsum("ij,ij->i", u, bz)), 0, 1))
        return tilt + math.pi / scanner["h"]
    d_az = scanner["hfov"] / scanner["h"]
    d_el = scanner["vfov"] / (scanner["v"] - 1)
    return np.full(u.shape[0], 0.5 * (d_az + d_el))


def khatib(rho, gains, nav):
    with np.errstate(divide="ignore", invalid="ignore"):
        f = gains.k_r * (1 / rho - 1 / nav.rho_max_m) / rho**2
    return np.where(rho <= nav.rho_max_m, f, 0.0)


def impulse_peak(gains) -> float:
    """max |h(t)| of 1/(s^4 + k_jerk s^3 + k_acc s^2 + k_vel s + k_a), from its residues."""
    poles = np.roots([1.0, gains.k_jerk, gains.k_acc, gains.k_vel, gains.k_a])
    assert np.all(poles.real < 0)
    t = np.arange(0.0, 40.0 / min(-poles.real), 1e-3)
    h = sum(
        np.exp(p * t) / np.prod([p - q for j, q in enumerate(poles) if j != i])
        for i, p in enumerate(poles)
    )
    return float(np.max(np.abs(np.real(h))))


def position_budget(exact, obstacles, scanner) -> float:
    """The first-order bound (m) on |p_laser - p_exact| (module docstring); ``exact`` stored
    at every step."""
    sc = exact.scenario
    assert sc.output_dt_s == sc.dt_s
    g, nav = sc.gains, sc.navigation
    p = exact.position_m
    att = np.c_[exact.phi, exact.theta, exact.psi]
    rho_real, D, a, u, cyl, second = nearest_surface(p, obstacles)
    alpha = alpha_of(scanner, u, att)
    T, gamma = range_and_angle_bounds(rho_real, D, a, alpha, cyl)
    gamma = np.where(second <= T, math.pi, gamma)  # another obstacle could give the return
    rho = rho_real - nav.radius_m
    F = khatib(rho, g, nav)
    F_far = khatib(T - nav.radius_m, g, nav)
    dF = F * 2 * np.sin(np.minimum(gamma, math.pi) / 2) + np.abs(F - F_far)
    hold = 0.5 * sc.dt_s * np.linalg.norm(np.diff(-F[:, None] * u, axis=0), axis=1).sum()
    return impulse_peak(g) * (float(np.sum(dF[:-1]) * sc.dt_s) + hold)


# ---------------------------------------------------------------------------------------------
# runs


def load(name, extra=()):
    return quadfield.load_scenario(name, list(extra))


def scanner_of(scenario) -> dict:
    las = scenario.laser
    return {
        "pattern": las.pattern,
        "h": las.horizontal_rays,
        "v": las.vertical_rays,
        "hfov": las.horizontal_fov_rad,
        "vfov": las.vertical_fov_rad,
    }


@dataclass
class FineRun:
    name: str
    exact: object  # exact sensing, stored every step
    laser: object
    obstacles: list
    scanner: dict


@pytest.fixture(scope="module")
def fine_run():
    cache: dict = {}

    def get(name: str) -> FineRun:
        if name not in cache:
            duration, scanner = FINE[name]
            exact = quadfield.simulate(load(name, [f"duration_s={duration}", "output_dt_s=0.001"]))
            sc = load(name, [f"duration_s={duration}", LASER, "laser.rate_hz=1000", *scanner])
            assert sc.laser.noise_std_m == 0.0 and sc.laser.dropout_probability == 0.0
            laser = quadfield.simulate(sc)
            cache[name] = FineRun(name, exact, laser, report_obstacles(sc), scanner_of(sc))
        return cache[name]

    return get


@pytest.fixture(scope="module", params=REPORT_SIMS)
def fine(request, fine_run) -> FineRun:
    return fine_run(request.param)


@pytest.fixture(scope="module")
def authors_run():
    cache: dict = {}

    def get(name, extra=()):
        key = (name, tuple(extra))
        if key not in cache:
            cache[key] = quadfield.simulate(load(name, [*AUTHORS, *extra]))
        return cache[key]

    return get


def poses(run) -> np.ndarray:
    return np.c_[run.position_m, run.phi, run.theta, run.psi]


def recomputed_rho_est(run, dirs_B, obstacles, rows) -> np.ndarray:
    """rho_est of each row from a fresh numpy scan at the row's pose."""
    las, r = run.scenario.laser, run.scenario.navigation.radius_m
    out = np.empty(len(rows))
    all_poses = poses(run)
    for k, i in enumerate(rows):
        x = all_poses[i]
        ranges, _ = cast(x[:3], dirs_B @ rot(*x[3:]).T, obstacles, las.max_range_m)
        valid = ranges[np.isfinite(ranges) & (ranges >= las.min_range_m)]
        out[k] = valid.min() - r if valid.size else np.inf
    return out


# ---------------------------------------------------------------------------------------------
# (a) fine scans, noise off, a scan every step: the exact runs


def test_fine_runs_include_the_closest_approach(fine):
    full = quadfield.simulate(load(fine.name))
    short = fine.exact
    assert short.metrics["min_clearance_m"] == pytest.approx(
        full.metrics["min_clearance_m"], abs=1e-12
    )
    t_min = short.t[np.argmin(short.rho)]
    assert t_min < short.scenario.duration_s - 0.5


def test_fine_scan_flies_the_exact_path(fine):
    tol = position_budget(fine.exact, fine.obstacles, fine.scanner)
    exact_p = fine.exact.position_m[:: round(0.01 / 0.001)]
    assert exact_p.shape == fine.laser.position_m.shape
    dev = float(np.linalg.norm(fine.laser.position_m - exact_p, axis=1).max())
    assert dev <= tol, f"{fine.name}: deviation {dev:.3g} m above the budget {tol:.3g} m"
    assert fine.laser.metrics["status"] == "completed" and not fine.laser.metrics["collided"]
    clear_l, clear_e = fine.laser.metrics["min_clearance_m"], fine.exact.metrics["min_clearance_m"]
    assert abs(clear_l - clear_e) <= tol  # the clearance is 1-Lipschitz in the position
    # the comparison is not trivial: the obstacle moved the path well beyond the tolerance
    free = quadfield.simulate(
        load(fine.name, [f"duration_s={fine.laser.scenario.duration_s}", "obstacles=[]"])
    )
    assert np.linalg.norm(free.position_m - exact_p, axis=1).max() > 2 * tol


def test_fine_scan_rho_est_is_the_nearest_return_at_the_recorded_pose(fine):
    run = fine.laser
    dirs_B = run.scans.dirs_B
    sc = run.scenario.laser
    v = sc.vertical_rays if sc.pattern == "block" else 1
    np.testing.assert_array_equal(
        dirs_B, ray_directions_B(sc.horizontal_rays, v, sc.horizontal_fov_rad, sc.vertical_fov_rad)
    )
    rows = np.arange(0, len(run.t), 1 if sc.pattern == "ring" else 4)
    expected = recomputed_rho_est(run, dirs_B, fine.obstacles, rows)
    np.testing.assert_allclose(run.rho_est[rows], expected, rtol=0, atol=1e-9)


def test_fine_scan_rho_est_overestimates_rho_within_the_discretisation_bound(fine):
    run = fine.laser
    p, att = run.position_m, np.c_[run.phi, run.theta, run.psi]
    rho_real, D, a, u, cyl, _ = nearest_surface(p, fine.obstacles)
    np.testing.assert_allclose(rho_real - run.scenario.navigation.radius_m, run.rho, atol=1e-9)
    T, _ = range_and_angle_bounds(rho_real, D, a, alpha_of(fine.scanner, u, att), cyl)
    err = run.rho_est - run.rho
    assert np.all(np.isfinite(err))
    assert err.min() >= -1e-9
    assert np.all(err <= (T - rho_real) + 1e-9)
    # near the obstacle the estimate is close: at the closest approach within a few mm
    i = np.argmin(run.rho)
    assert err[i] <= 5e-3


# ---------------------------------------------------------------------------------------------
# (e) the scan log


def test_logged_hits_lie_on_obstacle_surfaces(fine):
    log = fine.laser.scans
    kinds, data = world_arrays(fine.laser.scenario.obstacles)
    assert len(log.t) > 0
    checked = 0
    for i in range(0, len(log.t), 10):
        hits = log.hits_W(i)
        fin = np.all(np.isfinite(hits), axis=1)
        assert fin.sum() > 0
        for hp in hits[fin]:
            d = min(distance_to(kinds, data, j, *map(float, hp))[0] for j in range(len(kinds)))
            assert abs(d) < 1e-6
            checked += 1
        # nothing before a hit or along a ray without return lies inside an obstacle
        o = log.pose[i, :3]
        dirs_W = log.dirs_B @ rot(*log.pose[i, 3:]).T
        reach = np.where(fin, log.ranges[i], fine.laser.scenario.laser.max_range_m)
        for frac in (0.25, 0.5, 0.75, 0.999):
            for q in o + dirs_W * (frac * reach)[:, None]:
                d = min(distance_to(kinds, data, j, *map(float, q))[0] for j in range(len(kinds)))
                assert d > 0.0
    assert checked > 100


def test_logged_ranges_are_the_independent_ray_casts(fine):
    log, las = fine.laser.scans, fine.laser.scenario.laser
    for i in range(0, len(log.t), 7):
        expected, grazing = cast(
            log.pose[i, :3], log.dirs_B @ rot(*log.pose[i, 3:]).T, fine.obstacles, las.max_range_m
        )
        got = log.ranges[i]
        same = np.isinf(got) == np.isinf(expected)
        assert np.all(same | grazing)
        both = np.isfinite(got) & np.isfinite(expected)
        np.testing.assert_allclose(got[both], expected[both], rtol=0, atol=1e-9)


def test_scan_log_count_times_and_poses(authors_run):
    run = authors_run("report-sim1")
    sc = run.scenario
    log = run.scans
    scan_every = round(1 / (sc.laser.rate_hz * sc.dt_s))
    assert scan_every == 100
    n_scans = round(sc.duration_s / sc.dt_s) // scan_every + 1  # 601: t = 0, 0.1, ..., 60 s
    keep_every = math.ceil(n_scans / sc.laser.keep_scans)
    assert len(log.t) == math.ceil(n_scans / keep_every)
    assert sc.laser.keep_scans / 2 < len(log.t) <= sc.laser.keep_scans
    np.testing.assert_allclose(
        log.t, np.arange(len(log.t)) * keep_every * scan_every * sc.dt_s, atol=1e-9
    )
    assert np.all(np.diff(log.t) > 0)
    assert log.ranges.shape == (len(log.t), 45 * 90) and log.pose.shape == (len(log.t), 6)
    # each logged pose is the trajectory's at that time
    rows = np.rint(log.t / sc.output_dt_s).astype(int)
    np.testing.assert_allclose(log.pose, poses(run)[rows], rtol=0, atol=1e-12)
    # ranges: inf or within [0, max_range]
    fin = np.isfinite(log.ranges)
    assert not np.isnan(log.ranges).any()
    assert np.all((log.ranges[fin] >= 0) & (log.ranges[fin] <= sc.laser.max_range_m))


@pytest.mark.parametrize("keep, expected", [(0, 0), (7, 7), (50, 34), (101, 101), (1000, 101)])
def test_keep_scans_decimates_the_log(authors_run, keep, expected):
    """10 s at 10 Hz: 101 scans; every ceil(101 / keep)-th is kept (7: every 15th, 50:
    every 3rd), never more than keep_scans."""
    run = authors_run("report-sim1", ["duration_s=10", f"laser.keep_scans={keep}"])
    n = 101
    assert expected == (0 if keep == 0 else math.ceil(n / math.ceil(n / keep)))
    assert len(run.scans.t) == expected <= keep
    assert run.scans.ranges.shape == (expected, 45 * 90)
    if expected:
        step = math.ceil(n / keep) * 0.1
        np.testing.assert_allclose(run.scans.t, np.arange(expected) * step, atol=1e-9)


def test_scan_rate_rounds_to_whole_steps():
    """300 Hz at dt 1 ms: a scan every round(3.33) = 3 steps."""
    sc = load(
        "report-sim1", ["duration_s=0.5", LASER, "laser.rate_hz=300", "laser.keep_scans=1000"]
    )
    run = quadfield.simulate(sc)
    np.testing.assert_allclose(np.diff(run.scans.t), 0.003, atol=1e-12)
    assert len(run.scans.t) == 500 // 3 + 1


def test_the_estimate_is_held_between_scans(authors_run):
    run = authors_run("report-sim1")
    sc = run.scenario
    per_scan = round(1 / (sc.laser.rate_hz * sc.output_dt_s))  # 10 rows per scan
    est = run.rho_est[: (len(run.t) - 1) // per_scan * per_scan].reshape(-1, per_scan)
    np.testing.assert_array_equal(est, np.repeat(est[:, :1], per_scan, axis=1))
    finite = np.isfinite(est[:, 0])
    assert finite.sum() > 100
    assert np.all(np.diff(est[finite, 0]) != 0)  # noisy scans: a new value every scan
    # at a logged scan the estimate is the nearest valid return of its logged ranges
    log = run.scans
    rows = np.rint(log.t / sc.output_dt_s).astype(int)
    for i, row in enumerate(rows):
        r = log.ranges[i]
        valid = r[np.isfinite(r) & (r >= sc.laser.min_range_m)]
        want = valid.min() - sc.navigation.radius_m if valid.size else np.inf
        assert run.rho_est[row] == want


def test_noisy_hits_lie_within_the_noise_of_the_surface(authors_run):
    run = authors_run("report-sim2")
    kinds, data = world_arrays(run.scenario.obstacles)
    sigma = run.scenario.laser.noise_std_m
    assert sigma == 0.005
    ds = []
    for i in range(0, len(run.scans.t), 5):
        hits = run.scans.hits_W(i)
        for hp in hits[np.all(np.isfinite(hits), axis=1)]:
            ds.append(distance_to(kinds, data, 0, *map(float, hp))[0])
    ds = np.array(ds)
    assert ds.size > 200
    assert np.abs(ds).max() < 7 * sigma  # a range error e moves the hit at most |e| off
    assert np.mean(np.abs(ds) > 1e-6) > 0.9  # and the noise is there


# ---------------------------------------------------------------------------------------------
# (b) the authors' sensor (45 x 90 block, 1-4 m, 10 Hz, 5 mm noise) on the report runs

SIM3_BLIND = (
    "the exact Sim 3 path passes 0.646 m from the cylinder surface (clearance 0.146 m), inside "
    "the authors' 1 m minimum range; returns below it are ignored, so the estimate stays at "
    "about 1 m - 0.5 m = 0.5 m, the repulsion saturates and the vehicle hits the cylinder "
    "near t = 3.5 s (min_clearance_m -0.03)"
)


@pytest.mark.parametrize(
    "name",
    [
        "report-sim1",
        "report-sim2",
    ],
)
def test_authors_sensor_avoids_every_obstacle(authors_run, name):
    run = authors_run(name)
    las = run.scenario.laser
    assert (las.pattern, las.horizontal_rays, las.vertical_rays) == ("block", 45, 90)
    assert (las.min_range_m, las.max_range_m, las.rate_hz, las.noise_std_m) == (
        1.0,
        4.0,
        10.0,
        0.005,
    )
    assert las.horizontal_fov_rad == pytest.approx(2 * math.pi)
    assert las.vertical_fov_rad == pytest.approx(math.pi)
    m = run.metrics
    assert m["min_clearance_m"] > 0.0
    assert not m["collided"] and m["status"] == "completed"


def test_authors_sensor_is_blind_below_its_minimum_range(authors_run):
    """The mechanism behind the Sim 3 failure: the sensed clearance never goes below
    min_range - r (less the noise) though the true one does; with a 0.1 m minimum range and
    the rest of the preset the run is clear."""
    run = authors_run("report-sim3")
    las, r = run.scenario.laser, run.scenario.navigation.radius_m
    floor = las.min_range_m - r - 7 * las.noise_std_m
    fin = np.isfinite(run.rho_est)
    assert run.rho_est[fin].min() >= floor
    assert run.rho.min() < las.min_range_m - r
    near = authors_run("report-sim3", ["laser.min_range_m=0.1"])
    assert near.metrics["min_clearance_m"] > 0 and not near.metrics["collided"]


def test_authors_estimate_tracks_the_clearance_where_it_matters(authors_run):
    """At each scan, with the nearest surface between the minimum and the maximum range, the
    sensed clearance is the true one plus the discretisation of the 8 deg x 2 deg block, give
    or take the noise (7 sigma: none of the ~1e7 noisy returns of the run goes farther)."""
    run = authors_run("report-sim1")
    las = run.scenario.laser
    per_scan = round(1 / (las.rate_hz * run.scenario.output_dt_s))
    rows = np.arange(0, len(run.t), per_scan)  # the rows where a scan was just taken
    rho_real, D, a, _, cyl, _ = nearest_surface(
        run.position_m[rows], report_obstacles(run.scenario)
    )
    alpha = np.full(rows.size, 0.5 * (2 * math.pi / 45 + math.pi / 89))
    T, _ = range_and_angle_bounds(rho_real, D, a, alpha, cyl)
    noise = 7 * las.noise_std_m
    sel = (rho_real > las.min_range_m + noise) & (T + noise < las.max_range_m)
    assert sel.sum() > 100
    err = run.rho_est[rows][sel] - run.rho[rows][sel]
    assert err.min() >= -noise
    assert np.all(err <= T[sel] - rho_real[sel] + noise)


def test_authors_sensor_is_blind_to_the_close_pass_of_sim3(authors_run):
    """The authors' sensor cannot see the close pass of Sim 3 (see SIM3_BLIND): a limit of
    that sensor, which a 0.1 m minimum range removes."""
    run = authors_run("report-sim3")
    assert run.metrics["collided"]
    first = int(np.argmax(run.rho <= 0))
    # just before contact the true clearance is below what the sensor can see (1 m - r)
    assert (
        np.min(run.rho[: first + 1])
        < run.scenario.laser.min_range_m - run.scenario.navigation.radius_m
    )


def test_contact_mode_takes_close_returns_as_contact_not_as_a_collision(authors_run):
    """With below_min_range = "contact" a return inside the minimum range is taken as contact by
    the guidance (rho_est = -r: the strongest repulsion); collisions are still judged by the true
    clearance (design §8)."""
    run = authors_run("report-sim3", ['laser.below_min_range="contact"'])
    contact = np.flatnonzero(run.rho_est < 0)
    assert contact.size > 0
    assert np.allclose(run.rho_est[contact], -run.scenario.navigation.radius_m)
    assert run.metrics["collided"] == bool(np.min(run.rho) <= 0)


# ---------------------------------------------------------------------------------------------
# (c) seeds


def test_a_seed_reproduces_a_noisy_run_bit_for_bit():
    extra = [*AUTHORS, "duration_s=10", "laser.dropout_probability=0.1"]
    a = quadfield.simulate(load("report-sim1", [*extra, "laser.seed=3"]))
    # disturb numpy's global stream and draw from another generator in between: the run has
    # its own generator and must not depend on either
    np.random.seed(99)
    ranges = np.empty(3)
    lp = laser_sensor(a.scenario)[0].params
    kinds, data = world_arrays(a.scenario.obstacles)
    other = np.random.default_rng(3)
    scan(0.0, 0.0, 7.0, attitude_trig(0.0, 0.0, 0.0), np.eye(3), kinds, data, lp, other, ranges)
    b = quadfield.simulate(load("report-sim1", [*extra, "laser.seed=3"]))
    c = quadfield.simulate(load("report-sim1", [*extra, "laser.seed=4"]))
    assert np.array_equal(a.rows, b.rows)
    assert np.array_equal(a.scans.ranges, b.scans.ranges)
    assert a.metrics == b.metrics
    assert not np.array_equal(a.rows, c.rows)
    assert not np.array_equal(np.isinf(a.scans.ranges), np.isinf(c.scans.ranges))
    # the noise does matter to the path, but only a little
    dev = np.abs(a.position_m - c.position_m).max()
    assert 0 < dev < 0.05


# ---------------------------------------------------------------------------------------------
# (d) both plants


@pytest.mark.slow
def test_model_and_chain_agree_with_laser_sensing(fine_run):
    """Sim 1 with the fine ring: the chain's attitude (from flatness) turns the rays as the
    model's does, so both fly the same path to integration error."""
    fine = fine_run("report-sim1")
    chain = quadfield.simulate(fine.laser.scenario, plant="chain")
    model = fine.laser
    assert chain.metrics["status"] == "completed"
    assert np.abs(model.position_m - chain.position_m).max() < 1e-6
    assert np.abs(model.psi - chain.psi).max() < 1e-6
    np.testing.assert_allclose(model.rho_est, chain.rho_est, rtol=0, atol=1e-6)
    np.testing.assert_allclose(model.scans.pose, chain.scans.pose, rtol=0, atol=1e-6)
    fin = np.isfinite(model.scans.ranges)
    np.testing.assert_array_equal(fin, np.isfinite(chain.scans.ranges))
    np.testing.assert_allclose(model.scans.ranges[fin], chain.scans.ranges[fin], atol=1e-6)


# ---------------------------------------------------------------------------------------------
# assembly


def test_laser_sensing_selects_the_laser_stage():
    exact = load("report-sim1")
    laser = load("report-sim1", [LASER])

    def stages(sc, plant):
        spec = compile_run(sc, plant).spec
        return spec.sensor, spec.planner

    assert isinstance(stages(exact, "model")[0], ExactSensor)
    assert isinstance(stages(exact, "model")[1], FieldPlanner)
    assert isinstance(stages(laser, "model")[0], LaserSensor)
    assert isinstance(stages(laser, "chain")[0], LaserSensor)
    assert isinstance(stages(laser, "chain")[1], FieldPlanner)
    tracking = load(
        "report-sim1",
        ['guidance="tracking"', 'tracking={reference={type="hold", position_m=[0,0,7]}}'],
    )
    assert isinstance(stages(tracking, "model")[1], TrackingPlanner)
    assert isinstance(stages(tracking, "model")[0], ExactSensor)
    assert quadfield.simulate(load("report-sim1", ["duration_s=1"])).scans is None


def test_laser_arrays_follow_the_scenario():
    sc = load("report-sim1", [*AUTHORS, "laser.rate_hz=40", "laser.keep_scans=30"])
    sensor, _ = laser_sensor(sc)
    dirs, lp, log = sensor.dirs_B, sensor.params, compile_run(sc).outputs.scan_log
    np.testing.assert_array_equal(dirs, ray_directions_B(45, 90, 2 * math.pi, math.pi))
    assert lp.scan_every == 25 and lp.dt_s == sc.dt_s and lp.seed == sc.laser.seed
    n = 60_000 // 25 + 1
    assert lp.keep_every == math.ceil(n / 30)
    assert log.shape == (math.ceil(n / lp.keep_every), 7 + 45 * 90)
    assert (lp.min_range_m, lp.max_range_m, lp.noise_std_m) == (1.0, 4.0, 0.005)
    # the nearest return of an all-miss scan: no obstacle seen
    rho, *_ = nearest_return(np.full(dirs.shape[0], np.inf), dirs, attitude_trig(0.0, 0.0, 0.0), lp)
    assert math.isinf(rho)


# ---------------------------------------------------------------------------------------------
# (f) bad input names its key

BAD = [
    (["laser.min_range_m=5", "laser.max_range_m=4"], "laser.min_range_m"),
    (["laser.min_range_m=4", "laser.max_range_m=4"], "laser.min_range_m"),
    (["laser.rate_hz=1001"], "laser.rate_hz"),
    (["laser.rate_hz=5000"], "laser.rate_hz"),
    (["laser.vertical_rays=3"], "laser.vertical_rays"),
    (["laser.noise_std_m=-0.01"], "laser.noise_std_m"),
    (["laser.dropout_probability=1.0"], "laser.dropout_probability"),
    (["laser.dropout_probability=1.5"], "laser.dropout_probability"),
    (["laser.dropout_probability=-0.1"], "laser.dropout_probability"),
    (
        ['guidance="tracking"', 'tracking={reference={type="hold", position_m=[0,0,7]}}'],
        "sensing",
    ),
    (['laser.preset="gazebo"'], "laser.preset"),
    (['obstacles=[{type="sphere", center_m=[4,4,8], radius_m=-1}]'], "obstacles.0.radius_m"),
    (['obstacles=[{type="cylinder", center_m=[3,5], radius_m=-0.5}]'], "obstacles.0.radius_m"),
    (['obstacles=[{type="box", center_m=[3,5,7], size_m=[1,0,1]}]'], "obstacles.0.size_m.1"),
    (['obstacles=[{type="sphere", center_m=[nan,4,8], radius_m=1}]'], "obstacles.0.center_m.0"),
    (
        ['obstacles=[{type="cylinder", center_m=[3,5,7], radius_m=1, axis=[0,0,0]}]'],
        "obstacles.0.axis",
    ),
    (['obstacles=[{type="halfspace", point_m=[3,0,0], normal=[0,0,0]}]'], "obstacles.0.normal"),
    (['obstacles=[{type="box", center_m=[0,0,7], size_m=[1,1,1]}]'], "start.position_m"),
    (['obstacles=[{type="halfspace", point_m=[1,0,0], normal=[1,0,0]}]'], "start.position_m"),
]


@pytest.mark.parametrize("overrides, key", BAD, ids=[b[1] + f"-{i}" for i, b in enumerate(BAD)])
def test_bad_scanner_or_obstacle_names_the_key(overrides, key):
    with pytest.raises(quadfield.InputError) as info:
        load("report-sim1", [LASER, *overrides])
    assert info.value.key == key
    assert f"key '{key}'" in str(info.value)


def test_the_limits_of_the_bad_values_are_accepted():
    """The edges of the checks above load: a scan every step, no noise, near-certain
    dropout, a ring with one row, a box and a wall just clear of the start."""
    for extra in (
        ["laser.rate_hz=1000"],
        ["laser.noise_std_m=0"],
        ["laser.dropout_probability=0.999"],
        ["laser.min_range_m=3.999", "laser.max_range_m=4"],
        ['laser.pattern="block"', "laser.vertical_rays=3", "laser.vertical_fov_rad=0.5"],
        ['laser.preset="none"'],
        ['obstacles=[{type="box", center_m=[0,0,8.6], size_m=[1,1,1]}]'],
        ['obstacles=[{type="halfspace", point_m=[-0.6,0,0], normal=[1,0,0]}]'],
    ):
        load("report-sim1", [LASER, *extra])
