"""A Foxglove live view of a flight: a WebSocket server that shows the run and takes goals.

``LiveView`` starts a Foxglove WebSocket server (``foxglove-sdk``; loopback unless told
otherwise) and publishes each ``Snapshot`` a live run hands it (design §16.4; frames as in design
§1.1: ``world`` z up, the body ``base_link``, the laser ``laser`` at the centre of mass):

- ``/pose`` (``foxglove.PoseInFrame``, frame ``world``) and ``/odom`` (``foxglove.Odometry``:
  pose in ``world``, linear velocity (m/s) and body rates (rad/s) in ``base_link``);
- ``/tf`` (``foxglove.FrameTransforms``): world -> base_link from the pose, base_link -> laser
  the identity;
- ``/scan``: a ring as ``foxglove.LaserScan``, a block as ``foxglove.PointCloud`` (x, y, z,
  range as float32, the returns only), in frame ``laser`` and stamped at the scan's time (a
  transform at that time is sent with it, so the scan sits where it was taken);
- ``/scene`` (``foxglove.SceneUpdate``): the obstacles (entity ``obstacles``), their influence
  region (``influence``, translucent: each C-obstacle grown by ``rho_max``), the goal (``goal``)
  and the path flown (``path/<k>``, line strips of at most ``PATH_CHUNK`` points each, a point
  every ``path_step_m``, the oldest chunks deleted past ``max_path_chunks``);
- ``/status`` (JSON): t, position, goal, distance, clearance, status and the goal rejections.

Messages carry the simulated time (their stamps and log times, ns). Publishing is throttled to
``max_rate_hz`` of wall time whatever the run's speed: the other calls of ``publish`` only
extend the path (a few microseconds). The obstacles are sent when the world changes and when a
client subscribes to ``/scene``; nothing is encoded while no client is connected.

Goals come on a client channel ``/goal`` (JSON encoding, schema ``GOAL_JSON_SCHEMA``:
``{"x": m, "y": m, "z": m, "yaw_rad": rad}``, ``yaw_rad`` optional: without it the goal keeps
its yaw). The server's thread only queues a payload (bounded, ``GOAL_QUEUE``); a worker thread
checks it and hands a valid goal to ``on_goal(x, y, z, yaw_rad)``, which returns None or the
reason it refuses; so goals are taken while the run is paused too. Every rejected
message (not JSON, wrong schema, NaN or inf, out of range, oversize, queue full, refused) is
counted by reason (``rejections``) and logged on the ``quadfield.live`` logger (the first
``LOG_FIRST`` of each reason, then every ``LOG_EVERY``-th). Nothing a client sends reaches the
run as an exception.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import queue
import re
import struct
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np

from quadfield.errors import InputError
from quadfield.live.snapshot import ScanFrame, Snapshot
from quadfield.model.quaternions import quaternion_from_matrix, quaternion_from_rpy, quaternion_z_to
from quadfield.world.domain import WORLD_LIMIT_M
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
    SPHERE,
    SPHERE_CENTER,
    SPHERE_RADIUS,
)

log = logging.getLogger("quadfield.live")

DEFAULT_HOST = "127.0.0.1"
"""Where the server listens unless told: loopback only."""
DEFAULT_PORT = 8765
"""Foxglove's usual WebSocket port."""
WORLD_FRAME = "world"
"""The world frame (z up, m)."""
BODY_FRAME = "base_link"
"""The vehicle's body frame (x forward, z up through the rotors)."""
LASER_FRAME = "laser"
"""The laser's frame: the body frame (the scanner sits at the centre of mass)."""
GOAL_TOPIC = "/goal"
"""The client channel goals arrive on."""
GOAL_JSON_SCHEMA: dict[str, Any] = {
    "title": "quadfield.Goal",
    "description": "A new goal for the vehicle: position (m, world frame) and yaw (rad).",
    "type": "object",
    "properties": {
        "x": {"type": "number", "description": "x (m)"},
        "y": {"type": "number", "description": "y (m)"},
        "z": {"type": "number", "description": "z (m), up"},
        "yaw_rad": {"type": "number", "description": "yaw psi (rad), optional: kept if left out"},
    },
    "required": ["x", "y", "z"],
    "additionalProperties": False,
}
"""The JSON schema of a goal message on ``/goal``."""
_NUMBER = {"type": "number"}
_MAYBE = {"type": ["number", "null"]}
STATUS_JSON_SCHEMA: dict[str, Any] = {
    "title": "quadfield.Status",
    "description": "The live run at a publication (SI units; null for an infinite clearance).",
    "type": "object",
    "properties": {
        "t_s": _NUMBER,
        "position_m": {"type": "array", "items": _NUMBER, "minItems": 3, "maxItems": 3},
        "goal": GOAL_JSON_SCHEMA,
        "distance_m": _NUMBER,
        "clearance_m": _MAYBE,
        "clearance_est_m": _MAYBE,
        "speed_mps": _NUMBER,
        "status": {"type": "string"},
        "plant": {"type": "string"},
        "scenario": {"type": "string"},
        "goals_accepted": {"type": "integer"},
        "rejections": {"type": "object", "additionalProperties": {"type": "integer"}},
    },
}
"""The JSON schema of a ``/status`` message."""
MAX_GOAL_BYTES = 1024
"""Largest goal payload accepted (bytes)."""
MAX_YAW_RAD = 2 * math.pi
"""Largest |yaw_rad| accepted (rad)."""
GOAL_QUEUE = 64
"""Goal payloads waiting to be checked; more are dropped (reason "queue full")."""
LOG_FIRST = 10
"""Rejections logged for each reason before only every ``LOG_EVERY``-th is."""
LOG_EVERY = 1000
"""After ``LOG_FIRST``, every ``LOG_EVERY``-th rejection of a reason is logged."""
PATH_CHUNK = 100
"""Points in one path line strip (entity ``path/<k>``)."""
INFINITE_LENGTH_M = 200.0
"""Length drawn for an infinite cylinder and side of the square drawn for a half-space (m)."""
HALFSPACE_THICKNESS_M = 0.02
"""Thickness of the slab drawn for a half-space, below its plane (m)."""

_OBSTACLE_RGBA = (0.55, 0.57, 0.62, 0.9)
_INFLUENCE_RGBA = (1.0, 0.6, 0.1, 0.12)
_GOAL_RGBA = (0.1, 0.8, 0.2, 0.9)
_PATH_RGBA = (0.2, 0.5, 1.0, 1.0)
_GOAL_KEYS = frozenset(("x", "y", "z", "yaw_rad"))

GoalHandler = Callable[[float, float, float, "float | None"], object]
"""``on_goal(x, y, z, yaw_rad)`` (m, rad; yaw None when the message gave none: keep the
current one): a string is the reason it refuses, anything else accepts; an exception refuses
with its message."""


def parse_address(text: str, where: str = "--foxglove") -> tuple[str, int]:
    """``HOST:PORT``, ``HOST`` or ``:PORT`` (an IPv6 host in brackets: ``[::1]:8765``) as
    ``(host, port)``; the missing part is ``DEFAULT_HOST`` or ``DEFAULT_PORT``. Port 0 asks
    for any free port. Raises ``InputError`` naming ``where`` for anything else."""
    text = text.strip()
    m = re.fullmatch(r"(?:\[([0-9A-Fa-f:.]+)\]|([A-Za-z0-9.\-]*))(?::(\d{1,5}))?", text)
    if m is None or not text:
        raise InputError(where, None, f"expected HOST:PORT (e.g. 127.0.0.1:8765), got {text!r}")
    host = m.group(1) or m.group(2) or DEFAULT_HOST
    port = int(m.group(3)) if m.group(3) is not None else DEFAULT_PORT
    if port > 65535:
        raise InputError(where, None, f"port {port} is not in 0..65535")
    return host, port


def _quaternion(q: Any) -> Any:
    """The Foxglove message of a quaternion x, y, z, w (4,)."""
    from foxglove import messages as fm

    return fm.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _rotation_WB(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_WB (3, 3) = Rz(psi) Ry(theta) Rx(phi) (rad), in plain numpy (no compile)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf],
        ]
    )


def check_goal_payload(data: bytes) -> tuple[float, float, float, float | None]:
    """The goal ``(x, y, z, yaw_rad)`` (m, rad; yaw None when the message has none) in a
    ``/goal`` payload (UTF-8 JSON, ``GOAL_JSON_SCHEMA``). Raises ``ValueError`` with a short reason: oversize, not UTF-8, not
    JSON, not an object, a missing or extra key, a value that is not a number (booleans are
    not), not finite, or beyond ``WORLD_LIMIT_M`` (m) / ``MAX_YAW_RAD`` (rad)."""
    if len(data) > MAX_GOAL_BYTES:
        raise ValueError(f"oversize: {len(data)} bytes > {MAX_GOAL_BYTES}")
    try:
        text = bytes(data).decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError("not UTF-8") from None
    try:
        obj = json.loads(text)
    except (ValueError, RecursionError):
        raise ValueError("not JSON") from None
    if not isinstance(obj, dict):
        raise ValueError("not a JSON object")
    extra = set(obj) - _GOAL_KEYS
    if extra:
        raise ValueError(f"unknown key {sorted(extra)[0][:40]!r}")
    values: list[float | None] = []
    for key in ("x", "y", "z", "yaw_rad"):
        if key not in obj:
            if key == "yaw_rad":
                values.append(None)
                continue
            raise ValueError(f"missing key {key!r}")
        v = obj[key]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"{key} is not a number")
        limit = MAX_YAW_RAD if key == "yaw_rad" else WORLD_LIMIT_M
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"{key} is not finite")
        if not -limit <= v <= limit:
            raise ValueError(f"{key} is out of range (|{key}| > {limit:g})")
        values.append(float(v))
    x, y, z, yaw = values
    assert x is not None and y is not None and z is not None
    return x, y, z, yaw


class LiveView:
    """A Foxglove WebSocket server showing a live run (see the module's text) and taking goals.

    ``host``/``port``: where it listens (loopback and 8765 by default; port 0 picks a free
    one, read it back from ``port``). ``on_goal(x, y, z, yaw_rad)`` (m, rad; yaw None when
    the message gives none) is called on the view's worker thread for each valid goal a client
    publishes on ``/goal`` (so it must take the run's lock); it returns None when it accepts,
    the reason (a string) when it refuses; an exception it raises counts as a refusal. ``max_rate_hz``: most publications per second of wall time.
    ``path_step_m``: spacing of the path's points (m). ``max_path_chunks``: path line strips
    kept (``PATH_CHUNK`` points each). ``influence``: draw the influence region.
    A port already in use raises ``InputError``. Use as a context manager or call ``close``.
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        on_goal: GoalHandler | None = None,
        *,
        max_rate_hz: float = 30.0,
        path_step_m: float = 0.05,
        max_path_chunks: int = 50,
        influence: bool = True,
        name: str = "quadfield",
    ) -> None:
        import foxglove
        from foxglove import channels as fch
        from foxglove.websocket import Capability

        if not (max_rate_hz > 0 and math.isfinite(max_rate_hz)):
            raise InputError("LiveView", "max_rate_hz", f"must be > 0, got {max_rate_hz!r}")
        self._on_goal = on_goal
        self._min_interval_s = 1.0 / max_rate_hz
        self._path_step_m = float(path_step_m)
        self._max_path_chunks = max(1, int(max_path_chunks))
        self._influence = influence
        self._lock = threading.Lock()
        self._rejections: Counter[str] = Counter()
        self._accepted = 0
        self._published = 0
        self._queue: queue.Queue[bytes | None] = queue.Queue(maxsize=GOAL_QUEUE)
        self._goal_channels: set[tuple[int, int]] = set()  # (client id, client channel id)
        self._subs: dict[int, set[int]] = {}  # client id -> channels it subscribes to
        self._resync = True  # send the whole scene on the next publication
        self._world_key: bytes | None = None
        self._goal_key: tuple | None = None
        self._last_pub_s = -math.inf
        self._last_scan_t: float | None = None
        self._path: list[list[tuple[float, float, float]]] = [[]]
        self._path_first_chunk = 0
        self._path_dirty = False
        self._last_point: tuple[float, float, float] | None = None
        self._context = foxglove.Context()
        listener = _Listener(self)
        try:
            self._server = foxglove.start_server(
                name=name,
                host=host,
                port=int(port),
                capabilities=[Capability.ClientPublish, Capability.Time],
                server_listener=listener,
                supported_encodings=["json"],
                context=self._context,
            )
        except Exception as err:  # the SDK raises RuntimeError for a port in use
            raise InputError(
                "--foxglove", None, f"cannot listen on {host}:{port}: {_first_line(err)}"
            ) from None
        ctx = self._context
        self._pose = fch.PoseInFrameChannel("/pose", context=ctx)
        self._odom = fch.OdometryChannel("/odom", context=ctx)
        self._tf = fch.FrameTransformsChannel("/tf", context=ctx)
        self._scan_channel: Any = None  # made at the first scan: LaserScan or PointCloud
        self._scan_ring = True
        self._scene = fch.SceneUpdateChannel("/scene", context=ctx)
        self._status = foxglove.Channel("/status", schema=STATUS_JSON_SCHEMA, context=ctx)
        self._closed = False
        self._worker = threading.Thread(target=self._work, name="quadfield-live-goals", daemon=True)
        self._worker.start()

    # -- properties -------------------------------------------------------------------------

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self._server.port)

    @property
    def rejections(self) -> dict[str, int]:
        """Rejected client messages so far, by reason (a copy)."""
        with self._lock:
            return dict(self._rejections)

    @property
    def rejected(self) -> int:
        """Rejected client messages so far, all reasons."""
        with self._lock:
            return sum(self._rejections.values())

    @property
    def accepted(self) -> int:
        """Goals handed to ``on_goal`` and accepted by it so far."""
        with self._lock:
            return self._accepted

    @property
    def published(self) -> int:
        """Snapshots published so far (the throttled calls of ``publish`` not counted)."""
        return self._published

    @property
    def clients(self) -> int:
        """Clients connected now that subscribe to a channel or publish goals."""
        with self._lock:
            goal_clients = {c for c, _ in self._goal_channels}
            return len({c for c, subs in self._subs.items() if subs} | goal_clients)

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the server and the worker (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._server.stop()
        except Exception as err:  # never raise into the run
            log.warning("stopping the Foxglove server: %s", _first_line(err))
        while True:
            try:
                self._queue.put(None, timeout=0.05)
                break
            except queue.Full:
                with contextlib.suppress(queue.Empty):
                    self._queue.get_nowait()
        self._worker.join(timeout=2.0)

    # -- goals -------------------------------------------------------------------------------

    def _reject(self, reason: str, detail: str = "") -> None:
        """Count a rejected client message under ``reason`` and log it (throttled)."""
        with self._lock:
            self._rejections[reason] += 1
            n = self._rejections[reason]
        if n <= LOG_FIRST or n % LOG_EVERY == 0:
            log.warning(
                "goal rejected (%s)%s [%d so far for this reason]",
                reason,
                f": {detail}" if detail else "",
                n,
            )

    def _receive(self, client_id: int, channel_id: int, data: bytes) -> None:
        """Server thread: queue a payload from a client (cheap; never blocks, never raises)."""
        if (client_id, channel_id) not in self._goal_channels:
            self._reject("unknown channel", f"client {client_id} channel {channel_id}")
            return
        if len(data) > MAX_GOAL_BYTES:
            self._reject("oversize", f"{len(data)} bytes > {MAX_GOAL_BYTES}")
            return
        try:
            self._queue.put_nowait(bytes(data))
        except queue.Full:
            self._reject("queue full", f"more than {GOAL_QUEUE} goals waiting")

    def _work(self) -> None:
        """Worker thread: check queued goals and hand the valid ones to ``on_goal``."""
        while True:
            data = self._queue.get()
            if data is None:
                return
            try:
                goal = check_goal_payload(data)
            except ValueError as err:
                self._reject(_reason_of(str(err)), str(err))
                continue
            if self._on_goal is None:
                self._reject("no goal handler")
                continue
            try:
                answer = self._on_goal(*goal)
            except Exception as err:  # the run's checks failed: say why, fly on
                answer = _first_line(err) or type(err).__name__
            if isinstance(answer, str):
                self._reject("refused", answer)
            else:
                with self._lock:
                    self._accepted += 1
                log.info("goal from a client: %.3f %.3f %.3f m, yaw %s rad", *goal[:3], goal[3])

    # -- publishing ---------------------------------------------------------------------------

    def publish(self, snapshot: Snapshot, force: bool = False) -> bool:
        """Show ``snapshot``: extend the path, and at most ``max_rate_hz`` times a second of
        wall time (or always with ``force``) publish every channel. Returns whether it
        published. Never raises: a failure is logged and the run goes on."""
        try:
            self._extend_path(snapshot)
            now = time.monotonic()
            if not force and now - self._last_pub_s < self._min_interval_s:
                return False
            self._last_pub_s = now
            self._publish(snapshot)
            self._published += 1
            return True
        except Exception as err:
            log.warning("Foxglove publication failed: %s", _first_line(err))
            return False

    def _extend_path(self, s: Snapshot) -> None:
        """Add the position to the path when it moved ``path_step_m`` from the last point."""
        st = s.state
        p = (float(st[0]), float(st[1]), float(st[2]))
        last = self._last_point
        if last is not None:
            dx, dy, dz = p[0] - last[0], p[1] - last[1], p[2] - last[2]
            if dx * dx + dy * dy + dz * dz < self._path_step_m * self._path_step_m:
                return
        if not (math.isfinite(p[0]) and math.isfinite(p[1]) and math.isfinite(p[2])):
            return
        chunk = self._path[-1]
        if len(chunk) >= PATH_CHUNK:
            chunk = [chunk[-1]]  # chunks share their joining point: the strip is unbroken
            self._path.append(chunk)
        chunk.append(p)
        self._last_point = p
        self._path_dirty = True

    def _publish(self, s: Snapshot) -> None:
        """Encode and send ``s`` on every channel a client subscribes to."""
        from foxglove import messages as fm

        ns = _ns(s.t_s)
        stamp = fm.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)
        st = s.state
        q = quaternion_from_rpy(float(st[3]), float(st[4]), float(st[5]))
        position = fm.Vector3(x=float(st[0]), y=float(st[1]), z=float(st[2]))
        orientation = _quaternion(q)
        pose = fm.Pose(position=position, orientation=orientation)
        with contextlib.suppress(Exception):  # a stopped server: the channels do nothing either
            self._server.broadcast_time(ns)
        if self._pose.has_sinks():
            self._pose.log(
                fm.PoseInFrame(timestamp=stamp, frame_id=WORLD_FRAME, pose=pose), log_time=ns
            )
        if self._odom.has_sinks():
            R = _rotation_WB(float(st[3]), float(st[4]), float(st[5]))
            v_B = R.T @ np.asarray(st[6:9], dtype=float)
            self._odom.log(
                fm.Odometry(
                    timestamp=stamp,
                    frame_id=WORLD_FRAME,
                    body_frame_id=BODY_FRAME,
                    pose=pose,
                    linear_velocity=fm.Vector3(x=float(v_B[0]), y=float(v_B[1]), z=float(v_B[2])),
                    angular_velocity=fm.Vector3(x=float(st[9]), y=float(st[10]), z=float(st[11])),
                ),
                log_time=ns,
            )
        if self._tf.has_sinks():
            self._tf.log(self._transforms(stamp, position, orientation), log_time=ns)
        scan = s.scan
        if scan is not None and scan.t_s != self._last_scan_t:
            self._last_scan_t = scan.t_s
            self._publish_scan(scan)
        self._publish_scene(s, stamp, ns)
        if self._status.has_sinks():
            self._status.log(self.status_of(s), log_time=ns)

    def _transforms(self, stamp: Any, position: Any, orientation: Any) -> Any:
        """world -> base_link at ``position``/``orientation``, base_link -> laser identity."""
        from foxglove import messages as fm

        return fm.FrameTransforms(
            transforms=[
                fm.FrameTransform(
                    timestamp=stamp,
                    parent_frame_id=WORLD_FRAME,
                    child_frame_id=BODY_FRAME,
                    translation=position,
                    rotation=orientation,
                ),
                fm.FrameTransform(
                    timestamp=stamp,
                    parent_frame_id=BODY_FRAME,
                    child_frame_id=LASER_FRAME,
                    translation=fm.Vector3(x=0.0, y=0.0, z=0.0),
                    rotation=fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
                ),
            ]
        )

    def _publish_scan(self, scan: ScanFrame) -> None:
        """The scan in frame ``laser`` at its own time, with the transform of that time."""
        from foxglove import channels as fch
        from foxglove import messages as fm

        ring = scan.pattern == "ring" or scan.vertical_rays == 1
        channel = self._scan_channel
        if channel is None or ring != self._scan_ring:  # the first scan says which message
            if channel is not None:
                channel.close()
            make = fch.LaserScanChannel if ring else fch.PointCloudChannel
            channel = self._scan_channel = make("/scan", context=self._context)
            self._scan_ring = ring
        if not channel.has_sinks():
            return
        ns = _ns(scan.t_s)
        stamp = fm.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)
        q = quaternion_from_rpy(*(float(a) for a in scan.rpy_rad))
        pos = scan.position_m
        if self._tf.has_sinks():
            self._tf.log(
                self._transforms(
                    stamp,
                    fm.Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
                    _quaternion(q),
                ),
                log_time=ns,
            )
        if ring:
            d = scan.dirs_B
            start = math.atan2(float(d[0, 1]), float(d[0, 0]))
            end = math.atan2(float(d[-1, 1]), float(d[-1, 0]))
            if len(d) > 1 and end <= start:
                end += 2 * math.pi
            channel.log(
                fm.LaserScan(
                    timestamp=stamp,
                    frame_id=LASER_FRAME,
                    start_angle=start,
                    end_angle=end,
                    ranges=[float(r) for r in scan.ranges_m],
                ),
                log_time=ns,
            )
            return
        points = point_cloud_xyzr(scan)
        channel.log(
            fm.PointCloud(
                timestamp=stamp,
                frame_id=LASER_FRAME,
                point_stride=16,
                fields=[
                    fm.PackedElementField(
                        name=n, offset=4 * i, type=fm.PackedElementFieldNumericType.Float32
                    )
                    for i, n in enumerate(("x", "y", "z", "range"))
                ],
                data=points.tobytes(),
            ),
            log_time=ns,
        )

    def _publish_scene(self, s: Snapshot, stamp: Any, ns: int) -> None:
        """Obstacles and influence when the world changed (or a client subscribed), the goal
        when it changed, the path's open chunk when it grew."""
        from foxglove import messages as fm

        if not self._scene.has_sinks():
            return
        resync = self._resync
        self._resync = False
        entities = []
        deletions = []
        world_key = np.ascontiguousarray(s.kinds).tobytes() + np.ascontiguousarray(s.data).tobytes()
        world_key += struct.pack("<dd", s.radius_m, s.rho_max_m)
        if resync or world_key != self._world_key:
            self._world_key = world_key
            entities.append(
                _entity(
                    fm, "obstacles", stamp, obstacle_primitives(s.kinds, s.data, _OBSTACLE_RGBA)
                )
            )
            if self._influence:
                grow = float(s.radius_m) + float(s.rho_max_m)
                entities.append(
                    _entity(
                        fm,
                        "influence",
                        stamp,
                        obstacle_primitives(s.kinds, s.data, _INFLUENCE_RGBA, grow),
                    )
                )
        goal_key = tuple(float(g) for g in s.goal)
        if resync or goal_key != self._goal_key:
            self._goal_key = goal_key
            entities.append(_goal_entity(fm, stamp, goal_key, float(s.radius_m)))
        if resync or self._path_dirty:
            self._path_dirty = False
            while len(self._path) > self._max_path_chunks:
                self._path.pop(0)
                deletions.append(
                    fm.SceneEntityDeletion(
                        timestamp=stamp,
                        type=fm.SceneEntityDeletionType.MatchingId,
                        id=f"path/{self._path_first_chunk}",
                    )
                )
                self._path_first_chunk += 1
            first = self._path_first_chunk
            chunks = range(len(self._path)) if resync else [len(self._path) - 1]
            if resync:
                deletions.append(
                    fm.SceneEntityDeletion(timestamp=stamp, type=fm.SceneEntityDeletionType.All)
                )
            for k in chunks:
                if len(self._path[k]) >= 2:
                    entities.append(_path_entity(fm, f"path/{first + k}", stamp, self._path[k]))
        if entities or deletions:  # a client applies the deletions first
            self._scene.log(fm.SceneUpdate(deletions=deletions, entities=entities), log_time=ns)

    def status_of(self, s: Snapshot) -> dict[str, Any]:
        """The ``/status`` message of ``s``: t (s), position (m), goal (x, y, z m, yaw rad),
        distance to the goal (m), clearance rho and the guidance's rho_est (m, None for inf),
        speed (m/s), status, plant, scenario, and the goal rejections by reason."""
        st = s.state
        pos = [float(st[0]), float(st[1]), float(st[2])]
        goal = [float(g) for g in s.goal]
        return {
            "t_s": float(s.t_s),
            "position_m": pos,
            "goal": {"x": goal[0], "y": goal[1], "z": goal[2], "yaw_rad": goal[3]},
            "distance_m": math.dist(pos, goal[:3]),
            "clearance_m": _finite_or_none(s.rho_m),
            "clearance_est_m": _finite_or_none(s.rho_est_m),
            "speed_mps": float(np.linalg.norm(np.asarray(st[6:9], dtype=float))),
            "status": s.status,
            "plant": s.plant,
            "scenario": s.scenario,
            "goals_accepted": self.accepted,
            "rejections": self.rejections,
        }


class _Listener:
    """The server's callbacks (they run on the server's thread: each is short and never
    raises)."""

    def __init__(self, view: LiveView) -> None:
        self._view = view

    def on_subscribe(self, client: Any, channel: Any) -> None:
        """A client subscribed: a new /scene subscriber gets the whole scene."""
        v = self._view
        with v._lock:
            v._subs.setdefault(int(client.id), set()).add(int(channel.id))
        if channel.topic == "/scene":
            v._resync = True
        log.info("client %d subscribed to %s", client.id, channel.topic)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        """A client unsubscribed (or left)."""
        v = self._view
        with v._lock:
            subs = v._subs.get(int(client.id))
            if subs is not None:
                subs.discard(int(channel.id))
                if not subs:
                    del v._subs[int(client.id)]
        log.debug("client %d unsubscribed from %s", client.id, channel.topic)

    def on_client_advertise(self, client: Any, channel: Any) -> None:
        """A client advertised a channel: only ``/goal`` in JSON is taken."""
        v = self._view
        if channel.topic != GOAL_TOPIC:
            v._reject("unknown topic", f"client {client.id} advertised {channel.topic[:80]!r}")
            return
        if channel.encoding != "json":
            v._reject("wrong encoding", f"{channel.encoding[:40]!r}, expected 'json'")
            return
        with v._lock:
            v._goal_channels.add((int(client.id), int(channel.id)))
        log.info("client %d publishes goals on %s", client.id, GOAL_TOPIC)

    def on_client_unadvertise(self, client: Any, client_channel_id: int) -> None:
        """A client withdrew a channel."""
        v = self._view
        with v._lock:
            v._goal_channels.discard((int(client.id), int(client_channel_id)))

    def on_message_data(self, client: Any, client_channel_id: int, data: bytes) -> None:
        """A client published: queue it for the worker."""
        try:
            self._view._receive(int(client.id), int(client_channel_id), data)
        except Exception as err:  # never into the server
            log.warning("client message dropped: %s", _first_line(err))

    def on_get_parameters(self, client: Any, param_names: list, request_id: Any = None) -> list:
        """No parameters."""
        return []

    def on_set_parameters(self, client: Any, parameters: list, request_id: Any = None) -> list:
        """No parameters."""
        return []

    def on_parameters_subscribe(self, param_names: list) -> None:
        """No parameters."""

    def on_parameters_unsubscribe(self, param_names: list) -> None:
        """No parameters."""

    def on_connection_graph_subscribe(self) -> None:
        """No connection graph."""

    def on_connection_graph_unsubscribe(self) -> None:
        """No connection graph."""

    def on_playback_control_request(self, request: Any) -> None:
        """No playback control."""
        return None


def point_cloud_xyzr(scan: ScanFrame) -> np.ndarray:
    """(k, 4) float32 x, y, z (m, laser frame) and range (m) of the scan's returns (finite
    ranges only)."""
    r = np.asarray(scan.ranges_m, dtype=float)
    hit = np.isfinite(r)
    pts = np.empty((int(hit.sum()), 4), dtype=np.float32)
    pts[:, :3] = scan.dirs_B[hit] * r[hit, None]
    pts[:, 3] = r[hit]
    return pts


def obstacle_primitives(
    kinds: np.ndarray, data: np.ndarray, rgba: tuple, grow_m: float = 0.0
) -> dict[str, list]:
    """Foxglove primitives drawing the obstacles ``(kinds, data)`` (``world.shapes``), each
    grown by ``grow_m`` (m): ``{"spheres": [...], "cylinders": [...], "cubes": [...]}``. An
    infinite cylinder is drawn ``INFINITE_LENGTH_M`` long, a half-space as a square slab of
    that side ``HALFSPACE_THICKNESS_M`` thick below its plane, a capsule as a cylinder and two
    spheres; a box's orientation is kept (grown boxes keep square corners)."""
    from foxglove import messages as fm

    color = fm.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    spheres: list = []
    cylinders: list = []
    cubes: list = []
    g = float(grow_m)

    def pose(c: np.ndarray, q: Any = (0.0, 0.0, 0.0, 1.0)) -> Any:
        return fm.Pose(
            position=fm.Vector3(x=float(c[0]), y=float(c[1]), z=float(c[2])),
            orientation=_quaternion(q),
        )

    def sphere(c: np.ndarray, r: float) -> None:
        spheres.append(
            fm.SpherePrimitive(
                pose=pose(c), size=fm.Vector3(x=2 * r, y=2 * r, z=2 * r), color=color
            )
        )

    def cylinder(c: np.ndarray, axis: np.ndarray, r: float, length: float) -> None:
        cylinders.append(
            fm.CylinderPrimitive(
                pose=pose(c, quaternion_z_to(axis)),
                size=fm.Vector3(x=2 * r, y=2 * r, z=length),
                bottom_scale=1.0,
                top_scale=1.0,
                color=color,
            )
        )

    for kind, row in zip(np.asarray(kinds).tolist(), np.asarray(data, dtype=float), strict=True):
        if kind == SPHERE:
            sphere(row[SPHERE_CENTER : SPHERE_CENTER + 3], row[SPHERE_RADIUS] + g)
        elif kind == CYLINDER:
            half = row[CYLINDER_HALF_LENGTH]
            length = INFINITE_LENGTH_M if not math.isfinite(half) else 2 * (half + g)
            c = row[CYLINDER_CENTER : CYLINDER_CENTER + 3]
            cylinder(c, row[CYLINDER_AXIS : CYLINDER_AXIS + 3], row[CYLINDER_RADIUS] + g, length)
        elif kind == BOX:
            R = row[BOX_ROTATION : BOX_ROTATION + 9].reshape(3, 3)
            h = row[BOX_HALF : BOX_HALF + 3] + g
            cubes.append(
                fm.CubePrimitive(
                    pose=pose(row[BOX_CENTER : BOX_CENTER + 3], quaternion_from_matrix(R)),
                    size=fm.Vector3(x=2 * h[0], y=2 * h[1], z=2 * h[2]),
                    color=color,
                )
            )
        elif kind == HALFSPACE:
            n = row[HALFSPACE_NORMAL : HALFSPACE_NORMAL + 3]
            c = row[HALFSPACE_POINT : HALFSPACE_POINT + 3] + n * (g - HALFSPACE_THICKNESS_M / 2)
            side = INFINITE_LENGTH_M
            cubes.append(
                fm.CubePrimitive(
                    pose=pose(c, quaternion_z_to(n)),
                    size=fm.Vector3(x=side, y=side, z=HALFSPACE_THICKNESS_M),
                    color=color,
                )
            )
        elif kind == CAPSULE:
            a = row[CAPSULE_A : CAPSULE_A + 3]
            b = row[CAPSULE_B : CAPSULE_B + 3]
            r = row[CAPSULE_RADIUS] + g
            length = float(np.linalg.norm(b - a))
            if length > 0:
                cylinder((a + b) / 2, (b - a) / length, r, length)
            sphere(a, r)
            if length > 0:
                sphere(b, r)
    return {"spheres": spheres, "cylinders": cylinders, "cubes": cubes}


def _entity(fm: Any, ident: str, stamp: Any, primitives: dict[str, list]) -> Any:
    """A scene entity in the world frame made of ``primitives``."""
    return fm.SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id=ident, **primitives)


def _goal_entity(fm: Any, stamp: Any, goal: tuple, radius_m: float) -> Any:
    """The goal: a sphere of the vehicle's radius and an arrow along its yaw."""
    x, y, z, yaw = goal
    r = max(radius_m, 0.05)
    color = fm.Color(r=_GOAL_RGBA[0], g=_GOAL_RGBA[1], b=_GOAL_RGBA[2], a=_GOAL_RGBA[3])
    q = quaternion_from_rpy(0.0, 0.0, yaw)
    return fm.SceneEntity(
        timestamp=stamp,
        frame_id=WORLD_FRAME,
        id="goal",
        spheres=[
            fm.SpherePrimitive(
                pose=fm.Pose(position=fm.Vector3(x=x, y=y, z=z), orientation=fm.Quaternion(w=1.0)),
                size=fm.Vector3(x=2 * r, y=2 * r, z=2 * r),
                color=color,
            )
        ],
        arrows=[
            fm.ArrowPrimitive(
                pose=fm.Pose(
                    position=fm.Vector3(x=x, y=y, z=z),
                    orientation=_quaternion(q),
                ),
                shaft_length=3 * r,
                shaft_diameter=r / 4,
                head_length=r,
                head_diameter=r / 2,
                color=color,
            )
        ],
    )


def _path_entity(fm: Any, ident: str, stamp: Any, points: list) -> Any:
    """One chunk of the path flown as a line strip in the world frame."""
    return fm.SceneEntity(
        timestamp=stamp,
        frame_id=WORLD_FRAME,
        id=ident,
        lines=[
            fm.LinePrimitive(
                type=fm.LinePrimitiveLineType.LineStrip,
                thickness=0.03,
                points=[fm.Point3(x=p[0], y=p[1], z=p[2]) for p in points],
                color=fm.Color(r=_PATH_RGBA[0], g=_PATH_RGBA[1], b=_PATH_RGBA[2], a=_PATH_RGBA[3]),
            )
        ],
    )


def _ns(t_s: float) -> int:
    """Simulated time ``t_s`` (s) as whole nanoseconds (0 for a negative or non-finite time)."""
    if not math.isfinite(t_s) or t_s <= 0:
        return 0
    return round(t_s * 1e9)


def _finite_or_none(value: float) -> float | None:
    """``value`` as a float, None when it is not finite (JSON has no inf)."""
    v = float(value)
    return v if math.isfinite(v) else None


def _first_line(err: BaseException) -> str:
    """The first line of ``err``'s message (its type when empty), at most 200 characters."""
    text = str(err).strip().splitlines()
    return (text[0] if text else type(err).__name__)[:200]


def _reason_of(problem: str) -> str:
    """The counted reason of a ``check_goal_payload`` problem: its words before any detail
    (``"x is not finite"`` -> ``"not finite"``, ``"oversize: 2000 bytes"`` -> ``"oversize"``)."""
    head = problem.split(":")[0]
    for marker in (" is not ", " is out of range"):
        if marker in head:
            return head[head.index(marker) + 4 :].split(" (")[0]
    if head.startswith(("missing key", "unknown key")):
        return head[:11]
    return head
