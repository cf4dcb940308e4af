"""quadfield video: frames drawn where things are, videos of the expected length, the CLI.

Where things are drawn is checked against a pinhole projection written here from the
renderer's scene camera (its position, forward and up) and the field of view, and MuJoCo's
segmentation rendering (the geom seen at each pixel): the vehicle, its front rotor (its
attitude), the back rotor and the obstacles must be seen at the pixels their known world
positions project to.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from quadfield.errors import InputError
from quadfield.model.frames import rotation_WB
from quadfield.scenario.loader import scenario_from_dict
from quadfield.sim.result import Result
from quadfield.sim.signals import TRAJECTORY_COLUMNS

video = pytest.importorskip("quadfield.viz.video")

try:
    video.gl_backend()
    RENDERS = True
except video.RenderBackendError:  # pragma: no cover - a machine without offscreen OpenGL
    RENDERS = False
needs_gl = pytest.mark.skipif(not RENDERS, reason="no offscreen OpenGL backend here")

W, H = 320, 192


def scenario(obstacles=(), start=(0.0, 0.0, 2.0), goal=(6.0, 4.0, 2.0), **extra):
    """A validated scenario with these obstacles (dicts as in TOML)."""
    return scenario_from_dict(
        {
            "name": "video-test",
            "duration_s": 4.0,
            "start": {"position_m": list(start)},
            "goal": {"position_m": list(goal)},
            "obstacles": list(obstacles),
            **extra,
        },
        "test",
    )


def flight(sc, t, pos, rpy) -> Result:
    """A Result flying the poses ``pos`` (n, 3), ``rpy`` (n, 3) at times ``t`` (n,)."""
    rows = np.zeros((len(t), len(TRAJECTORY_COLUMNS)))
    rows[:, 0], rows[:, 1:4], rows[:, 4:7] = t, pos, rpy
    return Result(scenario=sc, plant="model", rows=rows, metrics={})


def hover(sc, p, rpy=(0.0, 0.0, 0.0), duration=2.0) -> Result:
    t = np.linspace(0.0, duration, 21)
    return flight(sc, t, np.tile(p, (len(t), 1)), np.tile(rpy, (len(t), 1)))


def project(scene, point) -> tuple[float, float]:
    """Pixel (column, row) of the world point (m) in the last frame of ``scene``."""
    cams = scene.renderer.scene.camera
    pos = 0.5 * (np.array(cams[0].pos) + np.array(cams[1].pos))
    forward, up = np.array(cams[0].forward), np.array(cams[0].up)
    right = np.cross(forward, up)
    v = np.asarray(point, dtype=float) - pos
    depth = v @ forward
    if depth <= 0:
        return math.nan, math.nan  # behind the camera
    focal = 0.5 * scene.height / math.tan(math.radians(0.5 * scene.model.vis.global_.fovy))
    return 0.5 * scene.width + focal * (v @ right) / depth, 0.5 * scene.height - focal * (
        v @ up
    ) / depth


def seen(ids, pixel, radius=1) -> set[int]:
    """The geom ids seen within ``radius`` pixels of ``pixel`` (column, row)."""
    c, r = round(pixel[0] - 0.5), round(pixel[1] - 0.5)
    assert 0 <= c < ids.shape[1] and 0 <= r < ids.shape[0], pixel
    return set(
        ids[max(r - radius, 0) : r + radius + 1, max(c - radius, 0) : c + radius + 1].ravel()
    )


SPHERE = {"type": "sphere", "center_m": [3.0, 6.0, 2.0], "radius_m": 1.0}
KINDS = [
    SPHERE,
    {"type": "cylinder", "center_m": [4.0, 0.5], "radius_m": 0.6, "axis": [0.0, 0.0, 1.0]},
    {"type": "box", "center_m": [1.0, 4.0, 1.0], "size_m": [1.0, 1.4, 2.0], "yaw_rad": 0.4},
    {"type": "capsule", "a_m": [5.0, 7.0, 1.0], "b_m": [6.0, 7.0, 3.0], "radius_m": 0.4},
    {"type": "halfspace", "point_m": [0.0, 0.0, -0.5], "normal": [0.0, 0.0, 1.0]},
]


@needs_gl
def test_a_frame_is_not_blank_and_shows_every_obstacle_kind():
    sc = scenario(KINDS)
    res = hover(sc, [2.0, 2.0, 2.0])
    with video.FlightScene(res, W, H) as scene:
        rgb = scene.frame(1.0, "overview")
        ids = scene.segmentation(1.0, "overview")
    assert rgb.shape == (H, W, 3) and rgb.dtype == np.uint8
    assert rgb.std() > 10 and len(np.unique(rgb.reshape(-1, 3), axis=0)) > 50
    for i in scene.layout.obstacles:  # every obstacle covers pixels
        assert (ids == i).sum() > 20, (i, KINDS[i - 1]["type"])
    assert np.isin(ids, list(scene.layout.vehicle)).sum() > 0
    assert (ids == scene.layout.goal).sum() > 0


@needs_gl
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    x=st.floats(-3, 3),
    y=st.floats(-3, 3),
    z=st.floats(0.5, 4),
    yaw=st.floats(-math.pi, math.pi),
    roll=st.floats(-0.3, 0.3),
    pitch=st.floats(-0.3, 0.15),  # nose down past about 0.25 rad, the hub hides the front
)  # rotor's centre from the follow camera (behind, 22 degrees above)
def test_the_vehicle_and_its_attitude_are_drawn_where_they_project(x, y, z, yaw, roll, pitch):
    sc = scenario([SPHERE], start=(0.0, 0.0, 2.0), goal=(5.0, -3.0, 2.0))
    p = np.array([x, y, z])
    assume(np.linalg.norm(p - [0.0, 0.0, 2.0]) > 0.6)  # the start marker would hide parts,
    assume(np.hypot(x - 5.0, y + 3.0) > 3.5)  # the goal's pole could stand before the camera
    res = hover(sc, p, (roll, pitch, yaw))
    arm = sc._vehicle.arm_length_m
    R = np.asarray(rotation_WB(roll, pitch, yaw))
    lift = 0.09 * arm  # the rotor discs' height above the arms (video._vehicle_geoms)
    front_tip, back_tip = p + R @ [arm, 0, lift], p + R @ [-arm, 0, lift]
    with video.FlightScene(res, W, H) as scene:
        ids = scene.segmentation(1.0, "follow")
        vehicle = list(scene.layout.vehicle)
        front = set(vehicle[2:5])  # the front arm, its rotor disc and its motor
        back = set(vehicle[8:11])
        assert seen(ids, project(scene, p)) & set(vehicle)
        assert seen(ids, project(scene, front_tip), 0) <= front | {vehicle[0], vehicle[1]}
        assert seen(ids, project(scene, front_tip), 0) & front
        assert seen(ids, project(scene, back_tip), 0) & back
        # the follow camera looks at the vehicle: it is at the middle of the frame
        assert np.allclose(project(scene, p), (W / 2, H / 2), atol=1.0)


@needs_gl
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    centre=st.tuples(st.floats(-4, 8), st.floats(-4, 8), st.floats(1, 4)),
    radius=st.floats(0.4, 1.5),
    camera=st.sampled_from(video.CAMERAS),
)
def test_an_obstacle_is_drawn_where_it_projects(centre, radius, camera):
    ball = {"type": "sphere", "center_m": list(centre), "radius_m": radius}
    start, goal = np.array([-2.0, -2.0, 2.0]), np.array([8.0, -3.0, 2.0])
    c = np.array(centre)
    if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) < radius + 1.0:
        return  # the start or the goal inside or beside the ball: not a valid scenario here
    sc = scenario([ball], start=tuple(start), goal=tuple(goal))
    res = hover(sc, start)
    with video.FlightScene(res, W, H) as scene:
        ids = scene.segmentation(1.0, camera)
        cams = scene.renderer.scene.camera
        eye = 0.5 * (np.array(cams[0].pos) + np.array(cams[1].pos))
        if np.linalg.norm(eye - c) < radius + 0.1:
            return  # the camera inside the ball
        column, row = project(scene, c)
        if not (2 <= column < W - 2 and 2 <= row < H - 2):
            assert camera == "follow"  # the overview frames every obstacle
            return
        # the vehicle and start marker (at the start), the goal and its pole may stand in front
        markers = [start, *(goal * [1, 1, k] for k in np.linspace(0.0, 1.0, 21))]
        near = [np.hypot(*(np.array(project(scene, m)) - (column, row))) for m in markers]
        if min((d for d in near if np.isfinite(d)), default=math.inf) < 25.0:
            return
        assert seen(ids, (column, row), 0) == {scene.layout.obstacles[0]}


@needs_gl
def test_two_poses_of_a_flight_are_drawn_in_two_places():
    sc = scenario([SPHERE])
    t = np.linspace(0.0, 4.0, 401)
    pos = np.column_stack([1.5 * t, 0.5 * t, 2.0 + 0.2 * t])
    res = flight(sc, t, pos, np.zeros((len(t), 3)))
    with video.FlightScene(res, W, H) as scene:
        pixels = []
        for when in (0.5, 3.5):
            ids = scene.segmentation(when, "overview")
            p = pos[np.searchsorted(t, when)]
            pixel = project(scene, p)
            assert seen(ids, pixel, 2) & set(scene.layout.vehicle), when
            pixels.append(np.array(pixel))
        assert np.linalg.norm(pixels[0] - pixels[1]) > 20


@needs_gl
@pytest.mark.slow  # flies the laser loop (compiled once per source)
def test_the_path_and_laser_rays_are_drawn():
    sc = scenario([SPHERE], sensing="laser", laser={"max_range_m": 8.0})
    from quadfield.sim.simulation import simulate

    res = simulate(sc.with_overrides({"duration_s": 2.0}), "model")
    assert res.scans is not None and len(res.scans.t) > 0
    with video.FlightScene(res, W, H) as scene:
        scene.pose(1.9)
        scene.aim(1.9, "overview")
        scene.renderer.update_scene(scene.data, scene.camera)
        before = scene.renderer.scene.ngeom
        scene.decorate(1.9)
        added = scene.renderer.scene.geoms[before : scene.renderer.scene.ngeom]
        path = [g for g in added if np.allclose(g.rgba, video.PATH_RGBA)]
        rays = [g for g in added if np.allclose(g.rgba, video.RAY_RGBA)]
    assert len(path) + len(rays) == len(added)
    assert len(path) > 5  # the path so far, ending at the vehicle
    end = path[-1].pos + path[-1].size[2] * path[-1].mat[:, 2]  # a line: from pos, along z
    i = np.searchsorted(res.t, 1.9)
    w = (1.9 - res.t[i - 1]) / (res.t[i] - res.t[i - 1])
    assert np.allclose(end, (1 - w) * res.position_m[i - 1] + w * res.position_m[i], atol=1e-9)
    assert np.allclose(path[0].pos, res.position_m[0])
    latest = int(np.searchsorted(res.scans.t, 1.9, side="right")) - 1
    hits = int(np.isfinite(res.scans.ranges[latest]).sum())
    assert len(rays) == min(hits, video.MAX_RAYS) > 0
    expected = res.scans.hits_W(latest)
    expected = expected[np.all(np.isfinite(expected), axis=1)]
    for ray, hit in zip(rays, expected, strict=True):
        assert np.allclose(ray.pos, res.scans.pose[latest, :3])
        assert np.allclose(ray.pos + ray.size[2] * ray.mat[:, 2], hit, atol=1e-6)


@needs_gl
@pytest.mark.parametrize(("speed", "fps"), [(1.0, 10.0), (2.0, 10.0), (0.5, 8.0)])
def test_a_video_has_the_expected_frames_and_duration(tmp_path, speed, fps):
    import imageio_ffmpeg

    sc = scenario([SPHERE])
    res = hover(sc, [0.0, 0.0, 2.0], duration=3.0)
    info = video.render_video(res, tmp_path / "a.mp4", "overview", speed, fps, 160, 96)
    expected = math.ceil(3.0 * fps / speed) + 1
    assert info.frames == expected
    assert info.duration_s == pytest.approx(expected / fps)
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "a.mp4"))
    assert frames == expected
    assert seconds == pytest.approx(expected / fps, abs=0.5 / fps)
    assert os.listdir(tmp_path) == ["a.mp4"]


@needs_gl
def test_a_gif_has_the_expected_frames(tmp_path):
    import imageio.v3 as iio

    sc = scenario([SPHERE])
    res = hover(sc, [0.0, 0.0, 2.0], duration=1.0)
    info = video.render_video(res, tmp_path / "a.gif", "follow", 1.0, 10.0, 96, 64)
    frames = iio.imread(tmp_path / "a.gif", index=None)
    assert info.frames == len(frames) == 11
    assert frames.shape[1:3] == (64, 96)
    assert frames.std() > 5


@needs_gl
def test_an_interrupted_render_leaves_no_file(tmp_path):
    sc = scenario([SPHERE])
    res = hover(sc, [0.0, 0.0, 2.0], duration=3.0)
    target = tmp_path / "a.mp4"
    target.write_bytes(b"previous")

    def stop(done, total):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        video.render_video(res, target, "follow", 1.0, 10.0, 96, 64, progress=stop)
    assert os.listdir(tmp_path) == ["a.mp4"] and target.read_bytes() == b"previous"


@pytest.mark.parametrize(
    ("kwargs", "where"),
    [
        ({"camera": "side"}, "camera"),
        ({"speed": 0.0}, "speed"),
        ({"speed": float("nan")}, "speed"),
        ({"speed": -1.0}, "speed"),
        ({"speed": "2"}, "speed"),
        ({"fps": 0}, "fps"),
        ({"width": 161}, "width"),
        ({"width": 1280.0}, "width"),
        ({"height": 8}, "height"),
        ({"speed": 1e-4}, "speed"),  # past MAX_FRAMES
    ],
)
def test_bad_arguments_are_refused(tmp_path, kwargs, where):
    res = hover(scenario([SPHERE]), [0.0, 0.0, 2.0])
    with pytest.raises(InputError) as caught:
        video.render_video(res, tmp_path / "a.mp4", **kwargs)
    assert caught.value.message.startswith(where)
    assert os.listdir(tmp_path) == []


def test_targets_that_are_no_video_file_are_refused(tmp_path):
    res = hover(scenario([SPHERE]), [0.0, 0.0, 2.0])
    (tmp_path / "d.mp4").mkdir()
    for target, words in ((tmp_path / "d.mp4", "not a regular file"), (tmp_path / "a.avi", ".mp4")):
        with pytest.raises(InputError, match=words):
            video.render_video(res, target)


def test_frame_times_cover_the_flight():
    times = video.frame_times(0.0, 10.0, 30.0, 4.0)
    assert len(times) == math.ceil(10 * 30 / 4) + 1
    assert times[0] == 0.0 and times[-1] == 10.0
    assert np.allclose(np.diff(times)[:-1], 4.0 / 30.0)


def test_a_scene_mujoco_cannot_build_is_one_input_error(monkeypatch):
    """Every obstacle the schema accepts builds (a capsule of no length is written as its
    sphere); a geom MuJoCo refuses is still one line naming the obstacle."""
    from quadfield.physics import mujoco_plant

    sc = scenario([{"type": "capsule", "a_m": [3, 3, 2], "b_m": [3, 3, 2], "radius_m": 0.5}])
    video.check_scene(sc)
    refused = '<geom type="capsule" fromto="3 3 2 3 3 2" size="0.5"/>'
    monkeypatch.setattr(mujoco_plant, "obstacle_geoms", lambda kinds, data: [refused])
    with pytest.raises(InputError) as caught:
        video.check_scene(sc)
    assert "MuJoCo cannot build it" in caught.value.message
    assert "obstacles.0" in caught.value.message and "\n" not in caught.value.message


# --- the command line ----------------------------------------------------------------------


def cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    script = Path(sys.executable).with_name("quadfield")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "quadfield.cli"]
    return subprocess.run(
        [*command, "video", *args], capture_output=True, text=True, timeout=timeout
    )


def one_line_error(proc: subprocess.CompletedProcess, code: int, *words: str) -> None:
    assert proc.returncode == code, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for word in words:
        assert word in lines[0], lines[0]


SMALL = ("--width", "160", "--height", "96", "--fps", "10")


@needs_gl
@pytest.mark.slow  # four commands, two of them flying
def test_cli_on_a_scenario_and_on_its_run_folder(tmp_path):
    import imageio_ffmpeg

    flown = tmp_path / "flown.mp4"
    proc = cli("report-sim1", "--plant", "model", "--set", "duration_s=2", "--speed", "2",
               "--out", str(flown), *SMALL)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert imageio_ffmpeg.count_frames_and_secs(str(flown))[0] == 11
    run = tmp_path / "run"
    script = Path(sys.executable).with_name("quadfield")
    done = subprocess.run(
        [str(script), "run", "report-sim1", "--set", "duration_s=3",
         "--no-figures", "--out", str(run)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    shown = tmp_path / "shown.gif"
    proc = cli(str(run), "--out", str(shown), "--camera", "overview", *SMALL)
    assert proc.returncode == 0, proc.stderr
    assert "31 frames" in proc.stdout
    # an existing target without --force is refused and kept; with --force it is replaced
    before = shown.read_bytes()
    one_line_error(cli(str(run), "--out", str(shown), *SMALL), 2, "--out", "--force")
    assert shown.read_bytes() == before
    proc = cli(str(run), "--out", str(shown), "--speed", "3", "--force", *SMALL)
    assert proc.returncode == 0 and "11 frames" in proc.stdout, proc.stderr


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--camera", "side"], ["--camera", "follow or overview"]),
        (["--speed", "0"], ["--speed"]),
        (["--speed", "nan"], ["--speed"]),
        (["--speed", "-2"], ["--speed"]),
        (["--out", "x.avi"], ["--out", ".mp4"]),
        (["--plant", "gazebo"], ["--plant"]),
    ],
)
def test_cli_refuses_bad_options(tmp_path, args, words):
    proc = cli("report-sim1", *args)
    one_line_error(proc, 2, *words)


@needs_gl
def test_cli_refuses_bad_sources_and_targets(tmp_path):
    one_line_error(cli(str(tmp_path / "missing") + os.sep), 2, "missing", "no such folder")
    one_line_error(cli(str(tmp_path)), 2, "trajectory.csv")
    (tmp_path / "d.mp4").mkdir()
    one_line_error(cli("report-sim1", "--out", str(tmp_path / "d.mp4")), 2, "not a regular file")
    assert sorted(os.listdir(tmp_path)) == ["d.mp4"]


def test_a_backend_that_does_not_work_is_one_line_exit_1(tmp_path):
    """MUJOCO_GL set by the user is respected: where it cannot render, one line naming it
    and the Debian packages, exit 1, before anything is flown."""
    if video._probe("osmesa") is None:
        pytest.skip("OSMesa renders here")
    env = {**os.environ, "MUJOCO_GL": "osmesa"}
    script = Path(sys.executable).with_name("quadfield")
    done = subprocess.run(
        [str(script), "video", "report-sim1", "--out", str(tmp_path / "a.mp4")],
        capture_output=True, text=True, env=env, timeout=60,
    )  # fmt: skip
    one_line_error(done, 1, "MUJOCO_GL=osmesa", "libosmesa6", "libegl1")
    assert os.listdir(tmp_path) == []
