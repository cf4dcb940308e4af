"""A 3D video of a flight, rendered offscreen with MuJoCo's renderer (design §5.9).

The scene is an MJCF of its own, built from the run (``display_mjcf``): a grid floor, the
obstacles as the MuJoCo plant's geoms (``physics.mujoco_plant.obstacle_geoms``; an infinite
cylinder and a half-space cut to the flight's extent, for display only), the start and the
goal as markers, and the vehicle as a mocap body: a quadrotor in the plus configuration, its
four arms of the vehicle's arm length along the body axes, a rotor disc at each tip, the front
(+x, rotor 2) in red. For each frame the vehicle is put at the flight's pose at that instant
(the stored output steps, interpolated linearly), and the path flown so far (a line)
and the rays of the latest kept laser scan (lines from where it was taken to its returns) are
added to the scene as decoration geoms.

Cameras: ``follow`` chases the vehicle from behind its direction of travel (the displacement
over the last ``FOLLOW_HEADING_S`` s; its yaw when it hovers), ``overview`` is fixed and frames
the view box of the run (start, goal, the path and every bounded obstacle).

Frames: a flight of T s shown at ``speed`` F gives ``ceil(T fps / F) + 1`` frames at ``fps``,
the first at the start and the last at the end of the flight (video time = flight time / F).
Both formats are encoded by ffmpeg (imageio-ffmpeg), frames streamed to it: MP4 as H.264
(yuv420p), GIF with ffmpeg's 8-bit palette (its frame delays are whole hundredths of a
second, so 30 fps plays at about 33 fps). Files are written beside the target and renamed:
an interrupted render leaves no partial file.

Offscreen OpenGL needs no display: ``gl_backend`` picks EGL, else OSMesa (the first that
renders, probed in a short subprocess) unless the user set ``MUJOCO_GL``, which is respected.
When none works, ``RenderBackendError`` says what was tried and which Debian packages provide
each backend.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import secrets
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadfield.errors import InputError

CAMERAS = ("follow", "overview")
"""The camera names ``render_video`` and ``render_frame`` take."""
FORMATS = (".mp4", ".gif")
"""The video file suffixes written."""
BACKENDS = ("egl", "osmesa")
"""The offscreen OpenGL backends tried, in order, when ``MUJOCO_GL`` is not set."""
DEBIAN_PACKAGES = {"egl": "libegl1 libegl-mesa0 libgl1-mesa-dri", "osmesa": "libosmesa6"}
"""The Debian packages that provide each backend."""
FOLLOW_HEADING_S = 1.5
"""The follow camera looks along the displacement over this last stretch of the flight (s)."""
FOLLOW_ELEVATION_DEG = -22.0
"""Elevation of the follow camera (degrees, negative: looking down)."""
OVERVIEW_ELEVATION_DEG = -38.0
"""Elevation of the overview camera (degrees, negative: looking down)."""
FOVY_DEG = 45.0
"""Vertical field of view of both cameras (degrees)."""
MAX_PATH_POINTS = 1500
"""The most points of the path drawn (it is thinned evenly in arc length past that)."""
PATH_WIDTH_PX = 3.0
"""Width of the path line (pixels): a line, not capsules, since a software rasterizer spends
most of a frame on a long path's capsules (60 s of Sim 1: 230 ms a frame, 60 ms with lines)."""
PATH_RGBA = (0.95, 0.55, 0.05, 1.0)
"""Colour of the path."""
RAY_RGBA = (0.9, 0.1, 0.1, 0.6)
"""Colour of the laser rays."""
RAY_WIDTH_PX = 1.0
"""Width of a laser ray's line (pixels)."""
MAX_RAYS = 720
"""The most laser rays drawn per frame (every k-th ray of a larger scan)."""
MAX_SIDE_PX = 4096
"""Largest width or height of a frame (pixels)."""
MAX_SPEED = 1e6
"""Largest speed-up (flight seconds per video second)."""
MAX_FPS = 240.0
"""Largest frame rate (frames per second)."""
MAX_FRAMES = 200_000
"""Most frames in one video (about 1 h 50 min at 30 fps)."""
SAMPLES = 0
"""Multisampling of the offscreen buffer (MuJoCo's ``offsamples``): none, for speed with
software OpenGL (4 costs about 2.5 times the frame time there)."""


class RenderBackendError(RuntimeError):
    """No offscreen OpenGL backend works here; ``str()`` is one line naming what was tried
    and the Debian packages that provide each backend (an environment failure: exit 1)."""


# ---------------------------------------------------------------------------------------------
# the OpenGL backend

_backend: str | None = None

_PROBE = (
    "import mujoco\n"
    'm = mujoco.MjModel.from_xml_string(\'<mujoco><worldbody><geom size="1"/></worldbody>'
    "</mujoco>')\n"
    "r = mujoco.Renderer(m, 16, 16)\n"
    "d = mujoco.MjData(m)\n"
    "mujoco.mj_forward(m, d)\n"
    "r.update_scene(d)\n"
    "r.render()\n"
)


def _probe(name: str) -> str | None:
    """None when MuJoCo renders offscreen with ``MUJOCO_GL=name`` (tried in a subprocess,
    since a process cannot change its OpenGL platform once chosen); else the problem."""
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    env["MUJOCO_GL"] = name
    try:
        done = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return str(exc)
    if done.returncode == 0:
        return None
    lines = [line.strip() for line in done.stderr.splitlines() if line.strip()]
    return lines[-1][:200] if lines else f"exit status {done.returncode}"


def gl_backend() -> str:
    """The offscreen OpenGL backend for MuJoCo's renderer ("egl", "osmesa", or what the user
    set in ``MUJOCO_GL``), chosen once per process and exported as ``MUJOCO_GL``: the
    user's ``MUJOCO_GL`` when set (respected as it is), else the first of ``BACKENDS`` that
    renders. Call it before ``mujoco`` is first imported where possible (``quadfield video``
    does); when ``mujoco`` was imported already without a usable backend, its renderer is
    pointed at the chosen one. Raises ``RenderBackendError`` when none works."""
    global _backend
    if _backend is not None:
        return _backend
    user = os.environ.get("MUJOCO_GL", "").strip().lower()
    if user:
        problem = _probe(user)
        if problem is not None:
            raise RenderBackendError(_no_backend(f"{user} (set by the user: {problem})"))
        _backend = user
        return user
    tried = []
    for name in BACKENDS:
        problem = _probe(name)
        if problem is None:
            os.environ["MUJOCO_GL"] = name
            _adopt(name)
            _backend = name
            return name
        tried.append(f"{name} ({problem})")
    raise RenderBackendError(_no_backend("; ".join(tried)))


def _no_backend(tried: str) -> str:
    packages = ", ".join(f"{DEBIAN_PACKAGES[n]} for {n.upper()}" for n in BACKENDS)
    return (
        f"cannot render offscreen: tried MUJOCO_GL={tried}; install {packages} "
        f"(apt-get install), or set MUJOCO_GL to a backend that works here"
    )


def _adopt(name: str) -> None:
    """Point an already imported ``mujoco`` at the backend ``name`` (its renderer reads the
    context class at construction)."""
    if "mujoco" not in sys.modules:
        return
    import importlib

    try:
        from mujoco.rendering.classic import gl_context  # type: ignore[import-not-found]
    except ImportError:
        return
    if getattr(gl_context, "_MUJOCO_GL", name) == name:
        return
    try:
        gl_context.GLContext = importlib.import_module(f"mujoco.{name}").GLContext
    except (ImportError, AttributeError, RuntimeError) as exc:
        raise RenderBackendError(
            _no_backend(f"{name} (mujoco was imported before the backend was chosen: {exc})")
        ) from None


# ---------------------------------------------------------------------------------------------
# the flight and the scene


@dataclass(frozen=True)
class VideoInfo:
    """What ``render_video`` wrote."""

    path: Path
    """The video file."""
    frames: int
    """Number of frames."""
    fps: float
    """Frame rate (frames per second)."""
    duration_s: float
    """Video duration, frames / fps (s)."""
    speed: float
    """Flight seconds per video second."""
    width: int
    """Frame width (pixels)."""
    height: int
    """Frame height (pixels)."""
    camera: str
    """The camera ("follow" or "overview")."""


@dataclass(frozen=True)
class _Layout:
    """Geom ids of the display model."""

    floor: int
    obstacles: range
    goal: int
    start: int
    vehicle: range
    box: tuple[np.ndarray, np.ndarray]
    """The view box (low (3,), high (3,)) (m): start, goal, path, bounded obstacles, floor."""


def _vehicle_geoms(arm_m: float) -> str:
    """The quadrotor's geoms (body frame, m): a hub, four arms along ±x and ±y reaching
    ``arm_m``, a rotor disc at each tip; the front (+x) arm and rotor red."""
    l = float(arm_m)
    hub, arm_r, disc_r, disc_h, lift = 0.28 * l, 0.045 * l, 0.42 * l, 0.012 * l, 0.09 * l
    parts = [
        f'<geom type="box" size="{hub!r} {hub!r} {0.1 * l!r}" material="hub"/>',
        f'<geom type="ellipsoid" size="{0.6 * hub!r} {0.6 * hub!r} {0.16 * l!r}" '
        f'pos="0 0 {0.05 * l!r}" material="hub"/>',
    ]
    for dx, dy in ((1, 0), (0, 1), (-1, 0), (0, -1)):
        material = "front" if dx == 1 else "arm"
        parts.append(
            f'<geom type="capsule" fromto="0 0 0 {dx * l!r} {dy * l!r} 0" '
            f'size="{arm_r!r}" material="{material}"/>'
        )
        parts.append(
            f'<geom type="cylinder" pos="{dx * l!r} {dy * l!r} {lift!r}" '
            f'size="{disc_r!r} {disc_h!r}" material="{"front_rotor" if dx == 1 else "rotor"}"/>'
        )
        parts.append(
            f'<geom type="cylinder" pos="{dx * l!r} {dy * l!r} {0.5 * lift!r}" '
            f'size="{1.5 * arm_r!r} {0.5 * lift!r}" material="arm"/>'
        )
    return "".join(parts)


def _display_world(
    kinds: np.ndarray, data: np.ndarray, low: np.ndarray, high: np.ndarray
) -> tuple[np.ndarray, list[int]]:
    """A copy of ``data`` whose infinite cylinders are cut to the view box ``low``..``high``
    (m) around the box centre's projection on their axis, and whose half-space points are
    that centre's projection on their plane; the indices of the half-spaces."""
    from quadfield.world.kinds import (
        CYLINDER,
        CYLINDER_AXIS,
        CYLINDER_CENTER,
        CYLINDER_HALF_LENGTH,
        HALFSPACE,
        HALFSPACE_NORMAL,
        HALFSPACE_POINT,
    )

    shown = np.array(data, dtype=float, copy=True)
    middle = 0.5 * (low + high)
    size = float(np.linalg.norm(high - low))
    planes = []
    for i, kind in enumerate(kinds):
        row = shown[i]
        if kind == CYLINDER and not math.isfinite(row[CYLINDER_HALF_LENGTH]):
            axis = row[CYLINDER_AXIS : CYLINDER_AXIS + 3]
            c = row[CYLINDER_CENTER : CYLINDER_CENTER + 3]
            row[CYLINDER_CENTER : CYLINDER_CENTER + 3] = c + axis * float(axis @ (middle - c))
            row[CYLINDER_HALF_LENGTH] = size
        elif kind == HALFSPACE:
            n = row[HALFSPACE_NORMAL : HALFSPACE_NORMAL + 3]
            p = row[HALFSPACE_POINT : HALFSPACE_POINT + 3]
            row[HALFSPACE_POINT : HALFSPACE_POINT + 3] = middle - n * float(n @ (middle - p))
            planes.append(i)
    return shown, planes


def _floor_height(kinds: np.ndarray, data: np.ndarray, lowest: float, ends_z: float) -> float:
    """Height (m) of the floor: the highest ground half-space (normal straight up) below the
    start and the goal (``ends_z``, m); else 0 m, or ``lowest`` (m) when the scene reaches
    below 0 m."""
    from quadfield.world.kinds import HALFSPACE, HALFSPACE_NORMAL, HALFSPACE_POINT

    grounds = [
        float(row[HALFSPACE_POINT + 2])
        for kind, row in zip(kinds, data, strict=True)
        if kind == HALFSPACE
        and row[HALFSPACE_NORMAL + 2] > 1.0 - 1e-9
        and row[HALFSPACE_POINT + 2] <= ends_z
    ]
    if grounds:
        return max(grounds)
    return 0.0 if lowest >= 0.0 else lowest


def _is_ground(row: np.ndarray, floor_z: float) -> bool:
    """Whether the half-space ``row`` is the floor at ``floor_z`` (m): normal straight up."""
    from quadfield.world.kinds import HALFSPACE_NORMAL, HALFSPACE_POINT

    return bool(
        row[HALFSPACE_NORMAL + 2] > 1.0 - 1e-9 and abs(row[HALFSPACE_POINT + 2] - floor_z) < 1e-9
    )


def _goal_pole(goal: np.ndarray, r_goal: float, floor_z: float) -> str:
    """A thin pole from the floor at ``floor_z`` (m) up to the goal marker (radius ``r_goal``,
    m): where the goal is in depth. A goal on the floor gets a point in its marker instead."""
    top = float(goal[2]) - r_goal
    if top - floor_z > 1e-3 * r_goal:
        return (
            f'<geom name="goal_pole" type="cylinder" fromto="{_f([goal[0], goal[1], floor_z])} '
            f'{_f([goal[0], goal[1], top])}" size="{0.1 * r_goal!r}" material="goal"/>'
        )
    return f'<geom name="goal_pole" type="sphere" pos="{_f(goal)}" size="{0.1 * r_goal!r}" material="goal"/>'


def _f(values: Any) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def display_mjcf(result: Any, width: int = 1280, height: int = 720) -> tuple[str, Any]:
    """The MJCF text of the display scene of ``result`` (a Result) for frames of ``width``
    by ``height`` pixels, and its geom layout (ids of the floor, obstacles, goal, start and
    vehicle geoms). Obstacle ``i`` is geom ``layout.obstacles[i]``."""
    from quadfield.physics.mujoco_plant import obstacle_geoms
    from quadfield.viz.figures import world_of
    from quadfield.viz.view3d import view_box

    sc = result.scenario
    kinds, data = world_of(result)
    low, high, _ = view_box(result)
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    ends_z = min(float(sc.start.position_m[2]), float(sc.goal.position_m[2]))
    floor_z = _floor_height(kinds, data, float(low[2]), ends_z)
    low[2] = min(float(low[2]), floor_z)  # the scene stands on the floor: infinite obstacles
    # are cut below it
    size = float(np.linalg.norm(high - low))
    middle = 0.5 * (low + high)
    shown, planes = _display_world(kinds, data, low, high)
    geoms = obstacle_geoms(kinds, shown)
    for i in planes:  # a half-space: a plane square of the box's diagonal, seen from its side
        geoms[i] = geoms[i].replace('size="0 0 1"', f'size="{size!r} {size!r} {0.05 * size!r}"')
    ground = [i for i in planes if _is_ground(shown[i], floor_z)]
    for i in ground:  # the ground itself: drawn as the floor, the grid floor hidden below it
        geoms[i] = geoms[i].replace("<geom ", '<geom material="grid" ', 1)
    grid_z = floor_z - 0.01 * size if ground else floor_z
    half = 0.5 * float(max(high[0] - low[0], high[1] - low[1])) + 0.25 * size
    cell = 10.0 ** math.floor(math.log10(max(half / 5.0, 1e-3)))
    arm = float(sc._vehicle.arm_length_m)
    r_goal = max(float(sc.tolerances.goal_m), arm)
    start, goal = np.asarray(sc.start.position_m), np.asarray(sc.goal.position_m)
    light = middle + np.array([0.3, -0.2, 1.0]) * size
    xml = (
        '<mujoco model="quadfield-video">'
        f'<statistic center="{_f(middle)}" extent="{0.5 * size!r}"/>'
        "<visual>"
        f'<global offwidth="{int(width)}" offheight="{int(height)}" fovy="{FOVY_DEG!r}"/>'
        f'<quality offsamples="{SAMPLES}" shadowsize="1024"/>'
        f'<map znear="{min(0.002, 0.02 / max(0.5 * size, 1e-9))!r}" zfar="60" haze="0.25"/>'
        '<headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0.1 0.1 0.1"/>'
        '<rgba haze="0.72 0.8 0.88 1"/>'
        "</visual><asset>"
        '<texture type="skybox" builtin="gradient" rgb1="0.72 0.8 0.88" rgb2="0.3 0.42 0.55" '
        'width="256" height="1536"/>'
        '<texture name="grid" type="2d" builtin="checker" rgb1="0.78 0.8 0.82" '
        'rgb2="0.7 0.72 0.75" width="256" height="256" mark="edge" markrgb="0.45 0.48 0.52"/>'
        f'<material name="grid" texture="grid" texrepeat="{1.0 / cell!r} {1.0 / cell!r}" '
        'texuniform="true"/>'
        '<material name="obstacle" rgba="0.45 0.55 0.72 1" specular="0.3" shininess="0.4"/>'
        '<material name="hub" rgba="0.15 0.15 0.17 1" specular="0.5"/>'
        '<material name="arm" rgba="0.3 0.3 0.33 1"/>'
        '<material name="front" rgba="0.85 0.12 0.1 1"/>'
        '<material name="rotor" rgba="0.2 0.2 0.2 0.55"/>'
        '<material name="front_rotor" rgba="0.9 0.2 0.15 0.6"/>'
        '<material name="goal" rgba="0.1 0.75 0.25 0.55"/>'
        '<material name="start" rgba="0.95 0.65 0.1 0.8"/>'
        "</asset>"
        '<default><geom contype="0" conaffinity="0" material="obstacle"/></default>'
        "<worldbody>"
        f'<light directional="true" pos="{_f(light)}" dir="-0.3 0.2 -1" castshadow="true" '
        'diffuse="0.55 0.55 0.55" specular="0.2 0.2 0.2"/>'
        f'<geom name="floor" type="plane" pos="{_f([middle[0], middle[1], grid_z])}" '
        f'size="{half!r} {half!r} {cell!r}" material="grid"/>'
        + "".join(geoms)
        + f'<geom name="goal" type="sphere" pos="{_f(goal)}" size="{r_goal!r}" material="goal"/>'
        f'<geom name="start" type="sphere" pos="{_f(start)}" size="{0.3 * r_goal!r}" '
        'material="start"/>'
        + _goal_pole(goal, r_goal, floor_z)
        + '<body name="vehicle" mocap="true">'
        + _vehicle_geoms(arm)
        + "</body>"
        "</worldbody></mujoco>"
    )
    n = len(geoms)
    n_vehicle = _vehicle_geoms(arm).count("<geom")
    layout = _Layout(0, range(1, 1 + n), 1 + n, 2 + n, range(4 + n, 4 + n + n_vehicle), (low, high))
    return xml, layout


@dataclass(frozen=True)
class _Flight:
    """The stored output steps of a run: times (s), positions (m), attitudes (rad)."""

    t: np.ndarray
    pos: np.ndarray
    rpy: np.ndarray
    scans: Any

    @classmethod
    def of(cls, result: Any) -> _Flight:
        rows = np.asarray(result.rows, dtype=float)
        t, pos, rpy = rows[:, 0], rows[:, 1:4], rows[:, 4:7]
        good = np.isfinite(t) & np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(rpy), axis=1)
        if not good.any():
            raise InputError("video", None, "the run has no finite state to show")
        return cls(t[good], pos[good], rpy[good], result.scans)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (m) and roll-pitch-yaw (rad) at ``t`` (s), linear between output steps."""
        ts = self.t
        if t <= ts[0] or len(ts) == 1:
            return self.pos[0], self.rpy[0]
        if t >= ts[-1]:
            return self.pos[-1], self.rpy[-1]
        k = int(np.searchsorted(ts, t, side="right")) - 1
        w = (t - ts[k]) / (ts[k + 1] - ts[k]) if ts[k + 1] > ts[k] else 0.0
        return (
            self.pos[k] + w * (self.pos[k + 1] - self.pos[k]),
            self.rpy[k] + w * (self.rpy[k + 1] - self.rpy[k]),
        )


def _path_points(flight: _Flight, size: float) -> np.ndarray:
    """Indices of the output steps kept for drawing the path: a point whenever the path has
    gone ``size / 1000`` (m) from the last kept one, at most ``MAX_PATH_POINTS``."""
    step = np.linalg.norm(np.diff(flight.pos, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(step)])
    spacing = max(size / 1000.0, arc[-1] / MAX_PATH_POINTS, 1e-9)
    marks = np.floor(arc / spacing)
    keep = np.flatnonzero(np.concatenate([[True], np.diff(marks) > 0]))
    return keep


def _build(mujoco: Any, xml: str, name: str, obstacles: range) -> Any:
    """``mujoco.MjModel`` of ``xml``; MuJoCo's refusal as one ``InputError`` naming the
    scenario ``name`` and, where MuJoCo names a geom, the obstacle (``obstacles``: their
    geom ids)."""
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        text = " ".join(str(exc).split())
        found = re.search(r"\bid (\d+)", text)
        problem = re.sub(r"^Error: ", "", text.split(" Element name")[0])
        geom = int(found.group(1)) if found else -1
        if geom in obstacles:
            problem += f" (obstacles.{geom - obstacles.start})"
        raise InputError(
            f"scenario '{name}'", None, f"MuJoCo cannot build it: {problem[:300]}"
        ) from None


def check_scene(scenario: Any) -> None:
    """Raise ``InputError`` (one line) when MuJoCo cannot build the obstacles of
    ``scenario`` (a Scenario), before anything is flown."""
    import mujoco

    from quadfield.physics.mujoco_plant import obstacle_geoms
    from quadfield.world.obstacles import world_arrays

    kinds, data = world_arrays(scenario.obstacles)
    low = np.full(3, -1.0)
    shown, planes = _display_world(kinds, data, low, -low)
    geoms = obstacle_geoms(kinds, shown)
    for i in planes:
        geoms[i] = geoms[i].replace('size="0 0 1"', 'size="1 1 1"')
    xml = '<mujoco><worldbody><geom type="sphere" size="1"/>' + "".join(geoms)
    _build(mujoco, xml + "</worldbody></mujoco>", scenario.name, range(1, 1 + len(geoms)))


def camera_axes(azimuth_deg: float, elevation_deg: float) -> tuple[np.ndarray, ...]:
    """(forward, right, up) unit vectors of MuJoCo's free camera at ``azimuth_deg`` and
    ``elevation_deg`` (degrees)."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.array([math.sin(az), -math.cos(az), 0.0])
    return forward, right, np.cross(right, forward)


def _fit_distance(
    box: tuple[np.ndarray, np.ndarray], azimuth_deg: float, elevation_deg: float, aspect: float
) -> float:
    """The distance (m) from the box centre at which a camera looking at it from
    ``azimuth_deg``, ``elevation_deg`` (degrees) sees all 8 corners of ``box`` (low, high)
    (m) with a 5 % margin, frames ``aspect`` = width / height wide."""
    low, high = box
    forward, right, up = camera_axes(azimuth_deg, elevation_deg)
    corners = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1])
                        for z in (low[2], high[2])]) - 0.5 * (low + high)  # fmt: skip
    tan_v = math.tan(math.radians(0.5 * FOVY_DEG)) / 1.05
    tan_h = tan_v * aspect
    depth = corners @ forward
    need = np.maximum(np.abs(corners @ right) / tan_h, np.abs(corners @ up) / tan_v) - depth
    return float(max(need.max(), 1e-3))


class FlightScene:
    """The display scene of one run and a MuJoCo renderer for frames of ``width`` by
    ``height`` pixels (see the module's docstring). ``frame(t, camera)`` renders the flight
    at ``t`` (s); ``renderer`` is the ``mujoco.Renderer`` (its ``scene.camera`` holds the
    camera of the last frame), ``layout`` the geom ids."""

    def __init__(self, result: Any, width: int = 1280, height: int = 720) -> None:
        """Build the scene of ``result`` (a Result); ``InputError`` when MuJoCo cannot build
        it, ``RenderBackendError`` when no offscreen OpenGL works."""
        gl_backend()
        import mujoco

        self.mujoco = mujoco
        self.result = result
        self.width, self.height = check_side(width, "width"), check_side(height, "height")
        self.flight = _Flight.of(result)
        self.xml, self.layout = display_mjcf(result, self.width, self.height)
        self.model = _build(mujoco, self.xml, result.scenario.name, self.layout.obstacles)
        self.data = mujoco.MjData(self.model)
        self.size = 2.0 * float(self.model.stat.extent)
        self.box = self.layout.box
        self.center = 0.5 * (self.box[0] + self.box[1])
        self.arm = float(result.scenario._vehicle.arm_length_m)
        self.path_keep = _path_points(self.flight, self.size)
        n_rays = 0 if result.scans is None else min(len(result.scans.dirs_B), MAX_RAYS)
        try:
            self.renderer = mujoco.Renderer(
                self.model,
                self.height,
                self.width,
                max_geom=self.model.ngeom + len(self.path_keep) + n_rays + 16,
            )
        except Exception as exc:
            if isinstance(exc, ValueError) and "framebuffer" in str(exc):
                raise
            raise RenderBackendError(
                _no_backend(f"{os.environ.get('MUJOCO_GL', '')} ({exc})".strip())
            ) from None
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        start = np.asarray(result.scenario.start.position_m, dtype=float)
        goal = np.asarray(result.scenario.goal.position_m, dtype=float)
        along = goal[:2] - start[:2]
        side = math.degrees(math.atan2(along[1], along[0])) if np.any(along) else 0.0
        self.overview_azimuth = side + 60.0  # looking across the start-goal line, obliquely
        self.overview_distance = _fit_distance(
            self.box, self.overview_azimuth, OVERVIEW_ELEVATION_DEG, self.width / self.height
        )
        self.follow_distance = float(np.clip(max(12.0 * self.arm, 0.12 * self.size), 1.0, 25.0))

    def close(self) -> None:
        """Free the renderer's OpenGL context."""
        self.renderer.close()

    def __enter__(self) -> FlightScene:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def pose(self, t: float) -> None:
        """Put the vehicle at its pose at ``t`` (s) and update the scene's kinematics."""
        from quadfield.physics.mujoco_plant import quat_from_rpy

        pos, rpy = self.flight.at(t)
        self.data.mocap_pos[0] = pos
        self.data.mocap_quat[0] = quat_from_rpy(float(rpy[0]), float(rpy[1]), float(rpy[2]))
        self.mujoco.mj_kinematics(self.model, self.data)

    def aim(self, t: float, camera: str) -> None:
        """Set the camera ``camera`` for the frame at ``t`` (s)."""
        cam = self.camera
        if camera == "overview":
            cam.lookat[:] = self.center
            cam.distance = self.overview_distance
            cam.azimuth = self.overview_azimuth
            cam.elevation = OVERVIEW_ELEVATION_DEG
            return
        pos, rpy = self.flight.at(t)
        before, _ = self.flight.at(t - FOLLOW_HEADING_S)
        moved = pos[:2] - before[:2]
        heading = (
            math.atan2(moved[1], moved[0])
            if float(np.hypot(*moved)) > 0.05 * self.arm
            else float(rpy[2])
        )
        cam.lookat[:] = pos
        cam.distance = self.follow_distance
        cam.azimuth = math.degrees(heading)
        cam.elevation = FOLLOW_ELEVATION_DEG

    def decorate(self, t: float) -> None:
        """Add the path flown up to ``t`` (s) and the latest kept laser scan to the scene."""
        mj, scene = self.mujoco, self.renderer.scene
        flight = self.flight
        pos, _ = flight.at(t)
        upto = self.path_keep[flight.t[self.path_keep] <= t]
        points = np.vstack([flight.pos[upto], pos[None, :]])
        rgba = np.array(PATH_RGBA, dtype=np.float32)
        eye, zero = np.eye(3).ravel(), np.zeros(3)
        for a, b in itertools.pairwise(points):
            if scene.ngeom >= scene.maxgeom or not np.any(b - a):
                continue
            g = scene.geoms[scene.ngeom]
            mj.mjv_initGeom(g, mj.mjtGeom.mjGEOM_LINE, zero, zero, eye, rgba)
            mj.mjv_connector(g, mj.mjtGeom.mjGEOM_LINE, PATH_WIDTH_PX, a, b)
            scene.ngeom += 1
        scans = flight.scans
        if scans is None or not len(scans.t):
            return
        i = int(np.searchsorted(scans.t, t, side="right")) - 1
        if i < 0:
            return
        hits = scans.hits_W(i)
        stride = max(1, math.ceil(len(hits) / MAX_RAYS))
        origin = np.asarray(scans.pose[i, :3], dtype=float)
        ray = np.array(RAY_RGBA, dtype=np.float32)
        for hit in hits[::stride]:
            if scene.ngeom >= scene.maxgeom or not np.all(np.isfinite(hit)):
                continue
            g = scene.geoms[scene.ngeom]
            mj.mjv_initGeom(g, mj.mjtGeom.mjGEOM_LINE, zero, zero, eye, ray)
            mj.mjv_connector(g, mj.mjtGeom.mjGEOM_LINE, RAY_WIDTH_PX, origin, hit)
            scene.ngeom += 1

    def frame(self, t: float, camera: str = "follow", out: np.ndarray | None = None) -> np.ndarray:
        """The RGB frame (height, width, 3) uint8 of the flight at ``t`` (s) seen by
        ``camera`` ("follow" or "overview"); into ``out`` when given."""
        camera = check_camera(camera)
        self.pose(t)
        self.aim(t, camera)
        self.renderer.update_scene(self.data, self.camera)
        self.decorate(t)
        return self.renderer.render(out=out)

    def segmentation(self, t: float, camera: str = "follow") -> np.ndarray:
        """The (height, width) geom id seen at each pixel of the frame at ``t`` (s) (-1:
        background or a decoration), for checks of where things are drawn."""
        camera = check_camera(camera)
        self.pose(t)
        self.aim(t, camera)
        self.renderer.update_scene(self.data, self.camera)
        self.renderer.enable_segmentation_rendering()
        try:
            seg = self.renderer.render()
        finally:
            self.renderer.disable_segmentation_rendering()
        ids = seg[:, :, 0].copy()
        ids[seg[:, :, 1] != int(self.mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids


# ---------------------------------------------------------------------------------------------
# checks


def check_camera(camera: Any, where: str = "--camera") -> str:
    """``camera`` when it is one of ``CAMERAS``; else ``InputError``."""
    if camera not in CAMERAS:
        raise InputError(where, None, f"{camera!r} is not a camera; use {' or '.join(CAMERAS)}")
    return str(camera)


def check_positive(value: Any, where: str, most: float) -> float:
    """``value`` as a float when it is a finite number in (0, ``most``]; else ``InputError``
    naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(where, None, f"expected a number, got {type(value).__name__}")
    number = float(value)
    if not (math.isfinite(number) and 0.0 < number <= most):
        raise InputError(where, None, f"{value!r} is not a number in (0, {most:g}]")
    return number


def check_side(value: Any, where: str) -> int:
    """``value`` (pixels) when it is an even whole number in [16, ``MAX_SIDE_PX``]; else
    ``InputError`` naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, int) or not 16 <= value <= MAX_SIDE_PX:
        raise InputError(
            where, None, f"{value!r} is not a whole number of pixels in [16, {MAX_SIDE_PX}]"
        )
    if value % 2:
        raise InputError(where, None, f"{value} is odd: H.264 needs an even number of pixels")
    return int(value)


def check_target(path: Any, where: str = "--out") -> Path:
    """``path`` as a Path when it names a video file this module writes (``.mp4`` or
    ``.gif``) that is absent or a regular file; else ``InputError`` naming ``where``."""
    from quadfield.io.outputs import is_regular_target

    if not isinstance(path, str | os.PathLike):
        raise InputError(where, None, f"expected a file path, got {type(path).__name__}")
    target = Path(path)
    if target.suffix.lower() not in FORMATS:
        raise InputError(where, None, f"'{target}': give a file ending in {' or '.join(FORMATS)}")
    if not is_regular_target(target):
        raise InputError(
            where, None, f"'{target}' is not a regular file (a folder, a device or a FIFO)"
        )
    return target


def frame_times(t0: float, t1: float, fps: float, speed: float, where: str = "speed") -> np.ndarray:
    """The flight times (s) of the frames of a flight from ``t0`` to ``t1`` (s) shown at
    ``fps`` frames per second, ``speed`` flight seconds per video second: ``ceil((t1 - t0)
    fps / speed) + 1`` frames ``speed / fps`` s apart, the last at ``t1``; ``InputError``
    naming ``where`` past ``MAX_FRAMES``."""
    n = math.ceil((t1 - t0) * fps / speed - 1e-9) + 1
    if n > MAX_FRAMES:
        raise InputError(
            where, None, f"{n} frames at {fps:g} fps: over {MAX_FRAMES}; give a larger speed-up"
        )
    return np.minimum(t0 + np.arange(n) * (speed / fps), t1)


# ---------------------------------------------------------------------------------------------
# the API


def render_frame(
    result: Any,
    t: float,
    camera: str = "follow",
    width: int = 1280,
    height: int = 720,
) -> np.ndarray:
    """One RGB frame (height, width, 3) uint8 of ``result`` (a Result) at flight time ``t``
    (s) seen by ``camera`` ("follow" or "overview"). Builds a scene for the one frame: use
    ``FlightScene`` for many."""
    camera = check_camera(camera, "camera")
    with FlightScene(result, width, height) as scene:
        return scene.frame(float(t), camera)


def render_video(
    result: Any,
    path: str | os.PathLike[str],
    camera: str = "follow",
    speed: float = 1.0,
    fps: float = 30.0,
    width: int = 1280,
    height: int = 720,
    progress: Callable[[int, int], None] | None = None,
) -> VideoInfo:
    """Render the flight of ``result`` (a Result: its scenario, trajectory and laser scans)
    into the video ``path`` (``.mp4``: H.264; ``.gif``) seen by ``camera`` ("follow" or
    "overview"), ``speed`` flight seconds per video second, ``fps`` frames per second,
    frames of ``width`` by ``height`` pixels (even numbers). ``progress(done, total)`` is
    called after each frame. The file is written beside ``path`` and renamed into place (an
    existing file there is replaced; a folder or a special file is refused with
    ``InputError``); an error or Ctrl-C leaves no partial file. Raises ``InputError`` for a
    bad argument or a scene MuJoCo cannot build, ``RenderBackendError`` when no offscreen
    OpenGL works. Returns a ``VideoInfo``."""
    camera = check_camera(camera, "camera")
    speed = check_positive(speed, "speed", MAX_SPEED)
    fps = check_positive(fps, "fps", MAX_FPS)
    target = check_target(path, "path")
    check_side(width, "width"), check_side(height, "height")
    flight = _Flight.of(result)
    times = frame_times(float(flight.t[0]), float(flight.t[-1]), fps, speed)
    target.parent.mkdir(parents=True, exist_ok=True)
    if target.is_symlink():
        target = Path(os.path.realpath(target))
    tmp = target.parent / f".{target.name}.{os.getpid()}-{secrets.token_hex(4)}{target.suffix}"
    try:
        with FlightScene(result, width, height) as scene:
            _encode(scene, times, camera, fps, tmp, progress)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
    return VideoInfo(target, len(times), fps, len(times) / fps, speed, width, height, camera)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _encode(
    scene: FlightScene,
    times: np.ndarray,
    camera: str,
    fps: float,
    tmp: Path,
    progress: Callable[[int, int], None] | None,
) -> None:
    """Render the frames at ``times`` (s) and write them into ``tmp``."""
    buffer = np.empty((scene.height, scene.width, 3), dtype=np.uint8)
    import imageio_ffmpeg

    if tmp.suffix.lower() == ".gif":  # streamed by ffmpeg: no frame is held in memory
        codec, pix_fmt, params = "gif", "rgb8", ["-loop", "0"]
    else:
        codec, pix_fmt = "libx264", "yuv420p"
        params = ["-preset", "veryfast", "-crf", "20", "-movflags", "+faststart"]
    writer = imageio_ffmpeg.write_frames(
        str(tmp),
        (scene.width, scene.height),
        fps=fps,
        codec=codec,
        pix_fmt_out=pix_fmt,
        quality=None,
        bitrate=None,
        macro_block_size=2,
        ffmpeg_log_level="error",
        output_params=params,
    )
    writer.send(None)
    try:
        for k, t in enumerate(times):
            writer.send(scene.frame(float(t), camera, out=buffer))
            if progress is not None:
                progress(k + 1, len(times))
    finally:
        writer.close()


# ---------------------------------------------------------------------------------------------
# run folders

_TRAJECTORY = "trajectory.csv"


def result_from_folder(folder: str | os.PathLike[str]) -> Any:
    """The Result of a folder written by ``quadfield run``: its ``trajectory.csv`` (every
    column ``Result`` holds), its ``metrics.json`` when readable, and its scenario: the
    folder's ``scenario.toml`` when there is one, else the built-in scenario its
    ``manifest.json`` names. No laser scans (the folder holds none). ``InputError`` (one
    line, naming the folder) when something needed is missing or unreadable."""
    import json

    from quadfield.errors import read_text
    from quadfield.scenario.loader import builtin_names, load_scenario
    from quadfield.sim.result import Result, read_csv
    from quadfield.sim.signals import TRAJECTORY_COLUMNS

    where = f"run folder '{folder}'"
    root = Path(folder)
    if not root.is_dir():
        raise InputError(where, None, "is not a folder (give a scenario or a folder of `run`)")
    if not (root / _TRAJECTORY).is_file():
        raise InputError(where, None, f"holds no {_TRAJECTORY}: give a folder written by `run`")
    columns = read_csv(root / _TRAJECTORY)
    missing = [name for name in TRAJECTORY_COLUMNS if name not in columns]
    if missing:
        raise InputError(
            f"trajectory '{root / _TRAJECTORY}'", None, f"lacks the columns {', '.join(missing)}"
        )
    rows = np.column_stack([columns[name] for name in TRAJECTORY_COLUMNS])
    manifest: dict[str, Any] = {}
    if (root / "manifest.json").is_file():
        try:
            manifest = json.loads(read_text(root / "manifest.json", where, what="manifest"))
        except ValueError:
            manifest = {}
        if not isinstance(manifest, dict):
            manifest = {}
    if (root / "scenario.toml").is_file():
        sc = load_scenario(root / "scenario.toml")
    else:
        name = manifest.get("scenario")
        if not isinstance(name, str) or name not in builtin_names():
            raise InputError(
                where,
                None,
                "names no built-in scenario in manifest.json and holds no scenario.toml: "
                "give the scenario itself",
            )
        sc = load_scenario(name)
    metrics: dict[str, Any] = {}
    if (root / "metrics.json").is_file():
        try:
            loaded = json.loads(read_text(root / "metrics.json", where, what="metrics"))
            metrics = loaded if isinstance(loaded, dict) else {}
        except ValueError:
            metrics = {}
    plant = manifest.get("plant") if isinstance(manifest.get("plant"), str) else "model"
    return Result(scenario=sc, plant=str(plant), rows=rows, metrics=metrics)


_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


def default_name(result: Any) -> str:
    """A file name for the video of ``result``: its scenario's name, made safe."""
    return (_SAFE.sub("-", str(result.scenario.name)).strip("-.") or "flight") + ".mp4"
