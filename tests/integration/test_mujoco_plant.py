"""MuJoCo as the plant: the scene it builds, its free flight against eq. (4), and the closed
loop on MuJoCo against the same sampled loop on eq. (4).

MuJoCo integrates the Newton–Euler equations of a free body with its own code (quaternions,
its RK4); the inputs enter as body-frame actuators, so at the same step MuJoCo and the RK4 of
``model.dynamics`` are the same scheme on the same equations, written independently: they must
agree to rounding (the observed difference is about 1e-14 m over a second).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import quadfield
from quadfield.model.dynamics import plant_derivative
from quadfield.model.frames import rotation_WB
from quadfield.physics.mujoco_plant import (
    MujocoPlant,
    quat_from_rpy,
    read_state,
    rpy_from_quat,
    scene_mjcf,
    write_state,
)
from quadfield.scenario.checks import obstacle_arrays
from quadfield.sim.sampled import simulate_sampled
from quadfield.world.shapes import CAPSULE, HALFSPACE, cast_ray, nearest

mujoco = pytest.importorskip("mujoco")
EVERY_KIND = (
    '[{type="sphere", center_m=[4, 0, 7], radius_m=1},'
    ' {type="cylinder", center_m=[0, 5], radius_m=0.8},'
    ' {type="cylinder", center_m=[-4, 0, 7], radius_m=0.5, axis=[1, 1, 0], length_m=3},'
    ' {type="box", center_m=[0, -5, 7], size_m=[1, 2, 3], rotation_rpy_rad=[0.3, 0.2, 0.1]},'
    ' {type="halfspace", point_m=[0, 0, -1], normal=[0, 0.1, 1]},'
    ' {type="capsule", a_m=[3, 3, 6], b_m=[4, 4, 8], radius_m=0.4}]'
)
"""A world of every obstacle kind (the infinite cylinder, the half-space), as --set TOML."""


def rk4_eq4(x0: np.ndarray, U: tuple, vp, dt: float, n: int) -> np.ndarray:
    """Eq. (4) by a plain NumPy RK4 (the reference for free flight)."""

    def f(s: np.ndarray) -> np.ndarray:
        out = np.zeros(14)
        plant_derivative(np.r_[s, 0.0, 0.0], *U, vp, out)
        return out[:12]

    y = x0.copy()
    for _ in range(n):
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        y = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


def plant_for(name: str, dt: float = 1e-3, sets: tuple = ()) -> tuple:
    sc = quadfield.load_scenario(name, list(sets))
    kinds, data = obstacle_arrays(sc)
    return sc, MujocoPlant(sc._vehicle, kinds, data, dt, sc.navigation.radius_m)


@pytest.mark.parametrize("seed", range(6))
def test_free_flight_under_constant_inputs_matches_eq4(seed):
    rng = np.random.default_rng(seed)
    sc, plant = plant_for("report-sim2")
    vp = sc._vehicle
    x0 = np.r_[rng.uniform(-3, 3, 3), rng.uniform(-0.4, 0.4, 3), rng.uniform(-1, 1, 6)]
    U = (float(rng.uniform(4, 9)), *rng.uniform(-0.05, 0.05, 2), float(rng.uniform(-1e3, 1e3)))
    plant.reset(x0)
    x = x0.copy()
    plant.advance(x, *U, 1000)
    np.testing.assert_allclose(x, rk4_eq4(x0, U, vp, 1e-3, 1000), rtol=0, atol=1e-11)


def test_drag_and_gyroscopic_terms_follow_eq4_to_first_order_in_the_step():
    """Held within a step, the state-dependent wrench costs O(dt): halving dt halves the gap."""
    sets = ("vehicle.drag_x=0.3", "vehicle.drag_p=0.2", "vehicle.rotor_speed_sum_rad_s=300")
    gaps = []
    for dt in (1e-3, 5e-4):
        sc, plant = plant_for("report-sim2", dt, sets)
        x0 = np.array([0, 0, 7, 0.1, -0.1, 0.2, 2.0, -1.0, 0.5, 1.0, -2.0, 0.5])
        U = (7.0, 0.02, -0.01, 100.0)
        plant.reset(x0)
        x = x0.copy()
        plant.advance(x, *U, round(0.5 / dt))
        gaps.append(np.abs(x - rk4_eq4(x0, U, sc._vehicle, dt, round(0.5 / dt))).max())
    assert gaps[0] < 5e-3 and 1.6 < gaps[0] / gaps[1] < 2.4, gaps  # 1e-3 m at 1 kHz here


def test_hover_holds():
    sc, plant = plant_for("report-sim2")
    vp = sc._vehicle
    x0 = np.array([1.0, 2.0, 7.0, 0, 0, 0.4, 0, 0, 0, 0, 0, 0])
    plant.reset(x0)
    x = x0.copy()
    plant.advance(x, vp.mass_kg * vp.gravity_m_per_s2, 0.0, 0.0, 0.0, 5000)
    np.testing.assert_allclose(x, x0, atol=1e-12)


def test_attitude_conversions_round_trip_on_random_states():
    rng = np.random.default_rng(3)
    qpos, qvel, back = np.zeros(7), np.zeros(6), np.zeros(12)
    for _ in range(2000):
        x = np.r_[rng.uniform(-5, 5, 3), rng.uniform(-3.1, 3.1), rng.uniform(-1.5, 1.5),
                  rng.uniform(-20, 20), rng.uniform(-5, 5, 6)]  # fmt: skip
        write_state(x, qpos, qvel)
        w, qx, qy, qz = qpos[3:7]
        # the quaternion's rotation is R_WB of the angles (design §1.1)
        R = np.array(
            [
                [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - w * qz), 2 * (qx * qz + w * qy)],
                [2 * (qx * qy + w * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - w * qx)],
                [2 * (qx * qz - w * qy), 2 * (qy * qz + w * qx), 1 - 2 * (qx * qx + qy * qy)],
            ]
        )
        np.testing.assert_allclose(R, rotation_WB(*x[3:6]), atol=1e-14)
        read_state(qpos, qvel, x[5] + rng.uniform(-3, 3), back)  # yaw of the nearest turn
        np.testing.assert_allclose(back, x, atol=1e-9)
    assert rpy_from_quat(*quat_from_rpy(0.0, 0.0, math.pi - 1e-9), -math.pi)[2] < -3.14


def test_the_scene_holds_every_obstacle_kind_where_the_world_does():
    """MuJoCo's own ray casts from the vehicle's scene hit where ``world.shapes`` says, for a
    world of every kind (the infinite cylinder as a long one, the half-space as a plane)."""
    sc, plant = plant_for(
        "report-sim1",
        sets=(f"obstacles={EVERY_KIND}", "start.position_m=[0, 0, 7]", "goal.position_m=[1, 1, 7]"),
    )
    kinds, data = obstacle_arrays(sc)
    m, d = plant.model, plant.data
    mujoco.mj_forward(m, d)
    rng = np.random.default_rng(5)
    hits = 0
    geomid = np.zeros(1, dtype=np.int32)
    vehicle = m.body("vehicle").id
    for _ in range(3000):
        origin = np.array([*rng.uniform(-2, 2, 2), rng.uniform(6, 8)])
        if nearest(kinds, data, *origin)[1] <= 0.05:
            continue
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        theirs = mujoco.mj_ray(m, d, origin, u, None, 1, vehicle, geomid)
        ours, index = cast_ray(kinds, data, *origin, *u, 100.0)
        if theirs < 0 or theirs > 100.0:  # MuJoCo sees nothing within range
            # ours may see the half-space from behind, which a MuJoCo plane never shows
            assert not math.isfinite(ours) or kinds[index] == HALFSPACE
            continue
        hits += 1
        assert ours == pytest.approx(theirs, abs=1e-9)
        assert index == geomid[0]  # geom ids are the world's obstacle indices
    assert hits > 1500


@pytest.mark.parametrize("name", ["report-sim1", "report-sim2", "report-sim3"])
def test_the_closed_loop_on_mujoco_follows_the_loop_on_eq4(name):
    """The same controller, sampled at 1 kHz with its inputs held, on MuJoCo and on eq. (4):
    the two engines integrate the same equations with the same RK4, so over 60 s the paths
    agree to rounding grown by the closed loop (observed 4e-14 m on Sim 1 and 2, 1e-11 m on
    the violent Sim 3); 1e-8 m leaves room for other platforms' rounding."""
    sc = quadfield.load_scenario(name)
    on_model = simulate_sampled(sc, 1e-3, "model")
    on_mujoco = simulate_sampled(sc, 1e-3, "mujoco")
    assert on_mujoco.metrics["status"] == on_model.metrics["status"]
    assert on_mujoco.rows.shape == on_model.rows.shape
    np.testing.assert_allclose(on_mujoco.position_m, on_model.position_m, rtol=0, atol=1e-8)
    np.testing.assert_allclose(on_mujoco.rows[:, 4:7], on_model.rows[:, 4:7], rtol=0, atol=1e-8)


def test_an_unknown_engine_is_one_input_error():
    sc = quadfield.load_scenario("report-sim1", ["duration_s=1"])
    with pytest.raises(quadfield.InputError, match="unknown engine 'bullet'"):
        simulate_sampled(sc, 1e-3, "bullet")


def test_simulate_and_the_command_line_fly_the_mujoco_plant(tmp_path):
    """``simulate(sc, "mujoco")`` is the sampled loop on MuJoCo at ``dt_s``; ``quadfield run
    --plant mujoco`` writes the same outputs as the other plants, marked with its plant."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    sc = quadfield.load_scenario("report-sim2", ["duration_s=5"])
    result = quadfield.simulate(sc, "mujoco")
    assert result.plant == "mujoco" and result.metrics["status"] == "completed"
    np.testing.assert_array_equal(result.rows, simulate_sampled(sc, sc.dt_s, "mujoco").rows)
    script = Path(sys.executable).with_name("quadfield")
    out = tmp_path / "out"
    proc = subprocess.run(
        [str(script), "run", "report-sim2", "--plant", "mujoco", "--no-figures", "--out",
         str(out), "--set", "duration_s=5"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["plant"] == "mujoco" and manifest["status"] == "completed"
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows, result.rows, rtol=1e-9, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["report-sim1", "report-sim2", "report-sim3"])
def test_mujoco_follows_the_continuous_model_to_the_tolerance_of_its_hold(name):
    """The cross-model tolerance (design §5.3). MuJoCo at the step dt and eq. (4)'s RK4 at dt
    agree to rounding (above), so what separates ``mujoco`` (the controller sampled every T,
    inputs held) from ``model`` (the controller at every RK4 stage) is the hold alone, an error
    of first order in T (design §11.6): e(T) = c T + O(T^2). Its constant comes from the same
    loop on eq. (4) at 2T and 4T: Richardson's e(T) = e(2T)^2 / e(4T) to O(T^2); the tolerance
    is that prediction with 25 % for the O(T^2) rest. Exact sensing, no saturation, 60 s."""
    sc = quadfield.load_scenario(name, ["output_dt_s=0.02"])  # rows at ticks of T, 2T, 4T
    T = sc.dt_s
    cont = quadfield.simulate(sc, "model")

    def gap(res):
        assert res.rows.shape == cont.rows.shape
        return float(np.max(np.linalg.norm(res.position_m - cont.position_m, axis=1)))

    e2, e4 = gap(simulate_sampled(sc, 2 * T, "model")), gap(simulate_sampled(sc, 4 * T, "model"))
    predicted = e2 * e2 / e4
    observed = gap(quadfield.simulate(sc, "mujoco"))
    assert 0.75 * predicted <= observed <= 1.25 * predicted, (observed, predicted, e2, e4)


def test_a_capsule_of_no_length_is_a_sphere_in_the_scene():
    """MuJoCo refuses a capsule whose ends coincide; the scene holds the sphere it is, and
    MuJoCo's rays meet it where ``world.shapes`` does."""
    sc = quadfield.load_scenario(
        "report-sim1",
        [
            "duration_s=0.5",
            'obstacles=[{type="capsule", a_m=[3, 3, 7], b_m=[3, 3, 7], radius_m=0.6}]',
        ],
    )
    kinds, data = obstacle_arrays(sc)
    model = mujoco.MjModel.from_xml_string(
        scene_mjcf(sc._vehicle, kinds, data, sc.dt_s, sc.navigation.radius_m)
    )
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    rng = np.random.default_rng(2)
    geomid = np.zeros(1, dtype=np.int32)
    hits = 0
    for _ in range(200):
        p = rng.uniform(-2, 8, 3)
        if nearest(kinds, data, *p)[1] <= 0:
            continue
        v = np.array([3.0, 3.0, 7.0]) + rng.uniform(-0.5, 0.5, 3) - p
        v /= np.linalg.norm(v)
        theirs = mujoco.mj_ray(model, d, p, v, None, 1, model.body("vehicle").id, geomid)
        ours = cast_ray(kinds, data, *p, *v, 100.0)[0]
        hits += math.isfinite(ours)
        assert ours == pytest.approx(theirs if theirs >= 0 else math.inf, abs=1e-9)
    assert hits > 50
    assert quadfield.simulate(sc, "mujoco").metrics["status"] == "completed"


def test_the_scene_gives_the_signed_distance_of_every_obstacle_kind():
    """MuJoCo's own distance query (``mj_geomDistance``) from a small sphere on the vehicle
    to each obstacle geom, plus the sphere's radius, is the signed distance ``world.shapes``
    gives, outside and inside every kind (the infinite cylinder as a long one, the half-space
    as a plane). Observed within 3e-15 m; asserted to 1e-9 m."""
    from quadfield.world.shapes import distance_to

    sc, plant = plant_for(
        "report-sim1",
        sets=(
            f"obstacles={EVERY_KIND}", "start.position_m=[0, 0, 7]", "goal.position_m=[1, 1, 7]",
            "navigation.radius_m=0.05",
        ),
    )  # fmt: skip
    kinds, data = obstacle_arrays(sc)
    m, d = plant.model, plant.data
    vehicle = m.body("vehicle").id
    probe = next(g for g in range(m.ngeom) if m.geom_bodyid[g] == vehicle)
    radius = float(m.geom_size[probe][0])
    distance = getattr(distance_to, "py_func", distance_to)
    rng = np.random.default_rng(1)
    fromto = np.zeros(6)
    checked = np.zeros((len(kinds), 2), dtype=int)  # outside, inside
    # points anywhere, and as many near each obstacle (about half of those inside it)
    centres = [
        (row[0:3] + row[3:6]) / 2 if k == CAPSULE else row[0:3]
        for k, row in zip(kinds, data, strict=True)
    ]
    points = [rng.uniform([-7, -8, -2], [7, 8, 10]) for _ in range(1200)]
    points += [c + rng.uniform(-1.2, 1.2, 3) for c in centres for _ in range(100)]
    for p in points:
        d.qpos[:3], d.qpos[3:7] = p, (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_forward(m, d)
        for i in range(len(kinds)):
            ours = distance(kinds, data, i, *p)[0]
            if abs(ours) > 3.0:
                continue
            theirs = mujoco.mj_geomDistance(m, d, probe, i, 10.0, fromto) + radius
            assert theirs == pytest.approx(ours, abs=1e-9), (i, p)
            checked[i, int(ours < 0)] += 1
    assert np.all(checked >= 5), checked  # every kind, from outside and from inside
