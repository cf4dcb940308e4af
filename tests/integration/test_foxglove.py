"""The Foxglove live view: a WebSocket client speaking the Foxglove protocol (``foxglove.sdk.v1``)
connects, reads the advertised channels, decodes what it receives with the advertised schemas
(protobuf descriptors from the advertisement, JSON) and checks it against the snapshots; it
publishes goals, a fuzzed stream of malformed ones, and reconnects."""

from __future__ import annotations

import asyncio
import base64
import json
import math
import random
import socket
import struct
import threading
import time
from typing import Any

import numpy as np
import pytest
import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from hypothesis import given, settings
from hypothesis import strategies as st

import quadfield
from quadfield.errors import InputError
from quadfield.live import foxglove_view as fv
from quadfield.live.foxglove_view import LiveView, check_goal_payload, parse_address
from quadfield.live.snapshot import ScanFrame, Snapshot
from quadfield.model.frames import rotation_WB
from quadfield.sensors.laser import ray_directions_B
from quadfield.world import shapes

SUBPROTOCOL = "foxglove.sdk.v1"
TOPICS = {"/pose", "/odom", "/tf", "/scan", "/scene", "/status"}


# -- snapshots from an offline run -------------------------------------------------------------


@pytest.fixture(scope="module")
def flight() -> Any:
    """Report Sim 1 flown offline for 3 s (its rows make the snapshots)."""
    sc = quadfield.load_scenario("report-sim1").model_copy(update={"duration_s": 3.0})
    return quadfield.simulate(sc)


def snapshots(result: Any, scan: ScanFrame | None = None, world: Any = None) -> list[Snapshot]:
    """One Snapshot per output row of ``result`` (the goal and world as flown)."""
    kinds, data = world if world is not None else result.world
    sc = result.scenario
    goal = (*sc.goal.position_m, sc.goal.yaw_rad)
    out = []
    for row in result.rows:
        state = np.concatenate([row[1:15]])  # x .. eta: the model view
        out.append(
            Snapshot(
                t_s=float(row[0]),
                state=state,
                inputs=row[[13, 15, 16, 17]].copy(),
                forces_N=row[19:23].copy(),
                rho_m=float(row[18]),
                rho_est_m=float(row[24]),
                goal=goal,
                kinds=kinds,
                data=data,
                radius_m=0.3,
                rho_max_m=1.5,
                scan=scan,
                status="completed",
                plant="model",
                scenario=sc.name,
            )
        )
    return out


def ring_scan(
    t_s: float = 0.505, n: int = 36, fov: float = 2 * math.pi, seed: int = 0
) -> ScanFrame:
    """A ring scan with random ranges, a few rays without return."""
    rng = np.random.default_rng(seed)
    ranges = rng.uniform(0.5, 4.0, n)
    ranges[rng.random(n) < 0.2] = np.inf
    return ScanFrame(
        t_s, np.array([0.1, 0.2, 7.0]), np.array([0.05, -0.02, 0.3]), ranges,
        ray_directions_B(n, 1, fov, 0.0), "ring", n, 1, fov, 0.0, 0.1, 4.0,
    )  # fmt: skip


def block_scan(t_s: float = 0.5, h: int = 12, v: int = 5, seed: int = 1) -> ScanFrame:
    """A block scan with random ranges, a few rays without return."""
    rng = np.random.default_rng(seed)
    ranges = rng.uniform(0.5, 4.0, h * v)
    ranges[rng.random(h * v) < 0.2] = np.inf
    return ScanFrame(
        t_s, np.array([0.1, 0.2, 7.0]), np.array([0.0, 0.1, -0.4]), ranges,
        ray_directions_B(h, v, 2 * math.pi, math.pi / 2), "block", h, v, 2 * math.pi,
        math.pi / 2, 0.1, 4.0,
    )  # fmt: skip


# -- a Foxglove WebSocket client ---------------------------------------------------------------


class Client:
    """A minimal Foxglove WebSocket client: server info, advertisements, subscriptions, binary
    message frames (op 1: subscription id u32, log time u64, payload), client publishing."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.channels: dict[int, dict] = {}
        self.by_topic: dict[str, dict] = {}
        self.subs: dict[int, int] = {}  # subscription id -> channel id
        self.received: list[tuple[str, int, bytes]] = []  # topic, log time, payload
        self.info: dict = {}
        self._decoders: dict[int, Any] = {}

    async def __aenter__(self) -> Client:
        self.ws = await websockets.connect(
            f"ws://127.0.0.1:{self.port}",
            subprotocols=[SUBPROTOCOL],
            max_size=2**24,
            close_timeout=1,
        )
        assert self.ws.subprotocol == SUBPROTOCOL
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.ws.close()

    def _take(self, msg: Any) -> None:
        if isinstance(msg, str):
            m = json.loads(msg)
            if m["op"] == "serverInfo":
                self.info = m
            elif m["op"] == "advertise":
                for ch in m["channels"]:
                    self.channels[ch["id"]] = ch
                    self.by_topic[ch["topic"]] = ch
            elif m["op"] == "unadvertise":
                for cid in m["channelIds"]:
                    ch = self.channels.pop(cid, None)
                    if ch is not None and self.by_topic.get(ch["topic"]) is ch:
                        del self.by_topic[ch["topic"]]
            return
        if msg[0] == 1:
            sub, log_time = struct.unpack_from("<IQ", msg, 1)
            cid = self.subs[sub]
            self.received.append((self.channels[cid]["topic"], log_time, bytes(msg[13:])))

    async def pump(self, seconds: float, until: Any = None) -> None:
        """Read messages for ``seconds`` (or until ``until()`` holds)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                msg = await asyncio.wait_for(self.ws.recv(), max(0.01, end - time.monotonic()))
            except TimeoutError:
                break
            self._take(msg)
            if until is not None and until():
                return

    async def subscribe(self, topics: set[str]) -> None:
        await self.pump(2.0, lambda: topics <= set(self.by_topic))
        subs = []
        for topic in sorted(topics):
            sid = len(self.subs) + 1
            self.subs[sid] = self.by_topic[topic]["id"]
            subs.append({"id": sid, "channelId": self.by_topic[topic]["id"]})
        await self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        await asyncio.sleep(0.2)

    async def advertise_goal(self, cid: int = 7, encoding: str = "json") -> None:
        ch = {"id": cid, "topic": "/goal", "encoding": encoding, "schemaName": "quadfield.Goal"}
        await self.ws.send(json.dumps({"op": "advertise", "channels": [ch]}))
        await asyncio.sleep(0.1)

    async def publish(self, payload: bytes, cid: int = 7) -> None:
        await self.ws.send(bytes([1]) + struct.pack("<I", cid) + payload)

    def decode(self, topic: str, payload: bytes) -> Any:
        """Decode ``payload`` with the schema the server advertised for ``topic``."""
        ch = self.by_topic[topic]
        if ch["encoding"] == "json":
            return json.loads(payload)
        assert ch["encoding"] == "protobuf" and ch["schemaEncoding"] == "protobuf"
        cls = self._decoders.get(ch["id"])
        if cls is None:
            fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(ch["schema"]))
            pool = descriptor_pool.DescriptorPool()
            for f in fds.file:
                pool.Add(f)
            cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(ch["schemaName"]))
            self._decoders[ch["id"]] = cls
        return cls.FromString(payload)

    def messages(self, topic: str) -> list[tuple[int, Any]]:
        return [(t, self.decode(topic, p)) for tp, t, p in self.received if tp == topic]


def quat_matrix(q: Any) -> np.ndarray:
    """Rotation matrix of a decoded quaternion (independent of the view's code)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


class Goals:
    """An ``on_goal`` that records the goals and refuses those below z = 0."""

    def __init__(self, delay_s: float = 0.0) -> None:
        self.got: list[tuple] = []
        self.delay_s = delay_s

    def __call__(self, x: float, y: float, z: float, yaw: float | None) -> str | None:
        if self.delay_s:
            time.sleep(self.delay_s)
        if z < 0:
            return "goal below the floor"
        if z > 100:
            raise InputError("live run", "goal", "lies outside the world's bounds")
        self.got.append((x, y, z, yaw))
        return None


def wait_for(cond: Any, seconds: float = 3.0) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


# -- tests ---------------------------------------------------------------------------------------


def test_channels_decode_to_the_snapshots(flight: Any) -> None:
    """Every advertised channel's messages decode with its schema and match the snapshots."""
    snaps = snapshots(flight, scan=ring_scan())
    picked = snaps[:: max(1, len(snaps) // 20)]
    with LiveView(port=0, on_goal=Goals()) as view:

        async def run() -> Client:
            async with Client(view.port) as c:
                view.publish(picked[0]._replace(scan=ring_scan(0.2)), force=True)  # adds /scan
                await c.subscribe(TOPICS)
                assert c.info["capabilities"] and "clientPublish" in c.info["capabilities"]
                assert "json" in c.info["supportedEncodings"]
                for s in picked:
                    assert view.publish(s, force=True)
                await c.pump(1.0)
                return c

        c = asyncio.run(run())
    schemas = {t: c.by_topic[t]["schemaName"] for t in TOPICS}
    assert schemas == {
        "/pose": "foxglove.PoseInFrame", "/odom": "foxglove.Odometry",
        "/tf": "foxglove.FrameTransforms", "/scan": "foxglove.LaserScan",
        "/scene": "foxglove.SceneUpdate", "/status": "quadfield.Status",
    }  # fmt: skip
    status_ch = c.by_topic["/status"]
    assert status_ch["encoding"] == "json" and status_ch["schemaEncoding"] == "jsonschema"
    status_schema = json.loads(status_ch["schema"])  # a JSON schema travels as text
    assert status_schema == fv.STATUS_JSON_SCHEMA
    by_ns = {fv._ns(s.t_s): s for s in picked}
    poses = c.messages("/pose")
    assert len(poses) == len(picked)
    for log_time, m in poses:
        s = by_ns[log_time]
        assert m.frame_id == "world"
        assert m.timestamp.seconds * 10**9 + m.timestamp.nanos == log_time
        assert [m.pose.position.x, m.pose.position.y, m.pose.position.z] == s.state[:3].tolist()
        R = np.asarray(rotation_WB(*s.state[3:6]))
        np.testing.assert_allclose(quat_matrix(m.pose.orientation), R, atol=1e-12)
    odoms = c.messages("/odom")
    assert len(odoms) == len(picked)
    for log_time, m in odoms:
        s = by_ns[log_time]
        R = np.asarray(rotation_WB(*s.state[3:6]))
        v = m.linear_velocity
        np.testing.assert_allclose(R @ [v.x, v.y, v.z], s.state[6:9], atol=1e-12)
        w = m.angular_velocity
        assert [w.x, w.y, w.z] == s.state[9:12].tolist()
        assert (m.frame_id, m.body_frame_id) == ("world", "base_link")
    tfs = c.messages("/tf")
    assert len(tfs) == len(picked) + 1  # one more at the scan's time
    for log_time, m in tfs:
        frames = [(t.parent_frame_id, t.child_frame_id) for t in m.transforms]
        assert frames == [("world", "base_link"), ("base_link", "laser")]
        if log_time in by_ns:
            tr = m.transforms[0].translation
            assert [tr.x, tr.y, tr.z] == by_ns[log_time].state[:3].tolist()
        ident = m.transforms[1]
        assert ident.rotation.w == 1.0 and ident.translation.x == 0.0
    statuses = c.messages("/status")
    assert len(statuses) == len(picked)
    for log_time, m in statuses:
        s = by_ns[log_time]
        assert m["t_s"] == s.t_s and m["position_m"] == s.state[:3].tolist()
        assert math.isclose(m["distance_m"], float(np.linalg.norm(s.state[:3] - s.goal[:3])))
        assert m["clearance_m"] == s.rho_m and m["status"] == "completed"
        assert [m["goal"][k] for k in ("x", "y", "z", "yaw_rad")] == list(s.goal)
        assert set(m) == set(status_schema["properties"])
    scans = c.messages("/scan")
    assert len(scans) == 1  # the same scan is sent once
    _, m = scans[0]
    scan = picked[0].scan
    assert m.frame_id == "laser" and m.timestamp.nanos == 505_000_000
    n = len(m.ranges)
    angles = m.start_angle + np.arange(n) * (m.end_angle - m.start_angle) / (n - 1)
    np.testing.assert_allclose(np.cos(angles), scan.dirs_B[:, 0], atol=1e-12)
    np.testing.assert_allclose(np.sin(angles), scan.dirs_B[:, 1], atol=1e-12)
    assert list(m.ranges) == scan.ranges_m.tolist()
    scene = c.messages("/scene")
    ids = [e.id for _, u in scene for e in u.entities]
    assert ids.count("obstacles") == 1 and ids.count("influence") == 1 and ids.count("goal") == 1
    obstacles = next(e for _, u in scene for e in u.entities if e.id == "obstacles")
    assert len(obstacles.cylinders) == 1  # report Sim 1: one infinite vertical cylinder
    cyl = obstacles.cylinders[0]
    assert cyl.size.z == fv.INFINITE_LENGTH_M and cyl.size.x == 2.0
    path_points = [
        p
        for _, u in scene
        for e in u.entities
        if e.id.startswith("path/")
        for p in e.lines[0].points
    ]
    assert len(path_points) >= 2


def test_block_scan_is_a_point_cloud() -> None:
    """A block scan goes out as a PointCloud of its returns: x, y, z, range float32."""
    scan = block_scan()
    snap = Snapshot(
        0.5, np.zeros(14), np.zeros(4), np.zeros(4), math.inf, math.inf, (1.0, 2.0, 3.0, 0.0),
        np.zeros(0, np.int64), np.zeros((0, 16)), 0.3, 1.5, scan, "completed", "model", "t",
    )  # fmt: skip
    with LiveView(port=0) as view:

        async def run() -> Client:
            async with Client(view.port) as c:
                await c.pump(0.3)
                assert "/scan" not in c.by_topic  # advertised at the first scan
                view.publish(snap, force=True)
                await c.subscribe({"/scan"})
                view.publish(snap._replace(scan=scan._replace(t_s=0.6)), force=True)
                await c.pump(0.5)
                return c

        c = asyncio.run(run())
    assert c.by_topic["/scan"]["schemaName"] == "foxglove.PointCloud"
    (_, m), *_ = c.messages("/scan")
    assert m.point_stride == 16 and [f.name for f in m.fields] == ["x", "y", "z", "range"]
    pts = np.frombuffer(m.data, dtype=np.float32).reshape(-1, 4)
    hit = np.isfinite(scan.ranges_m)
    np.testing.assert_allclose(pts[:, :3], scan.dirs_B[hit] * scan.ranges_m[hit, None], rtol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(pts[:, :3], axis=1), pts[:, 3], rtol=1e-5)


def test_goal_from_a_client_reaches_on_goal() -> None:
    """A client advertises /goal and publishes goals: valid ones reach ``on_goal`` exactly,
    a refused one is counted with its reason."""
    goals = Goals()
    with LiveView(port=0, on_goal=goals) as view:

        async def run() -> None:
            async with Client(view.port) as c:
                await c.pump(0.2)
                await c.advertise_goal()
                assert await asyncio.to_thread(wait_for, lambda: view.clients == 1)
                await c.publish(b'{"x": 1.5, "y": -2, "z": 3.25, "yaw_rad": 0.5}')
                await c.publish(b'{"x": 4, "y": 5, "z": 6}')
                await c.publish(b'{"x": 4, "y": 5, "z": -1}')
                await c.publish(b'{"x": 4, "y": 5, "z": 101}')
                assert await asyncio.to_thread(wait_for, lambda: view.rejected == 2)

        asyncio.run(run())
        assert wait_for(lambda: view.clients == 0)  # its goal channel went with it
        assert goals.got == [(1.5, -2.0, 3.25, 0.5), (4.0, 5.0, 6.0, None)]
        assert view.accepted == 2 and view.rejections == {"refused": 2}


def test_a_client_goal_turns_the_live_run() -> None:
    """A live run (report Sim 1 at 10x) watched by a client: the client publishes a goal behind
    the vehicle mid-flight, the run takes it (one inside the obstacle is refused), and the
    poses the client receives turn toward it and close more than half the distance."""
    from quadfield.live.runner import LiveRun, Pacer

    sc = quadfield.load_scenario("report-sim1")
    live = LiveRun(sc, "model", 25.0)
    pacer = Pacer(live)
    pacer.set_speed(10.0)
    new_goal = (-3.0, -2.0, 6.0, 0.0)

    with LiveView(port=0, on_goal=pacer.offer_goal) as view:
        pacer.viewers.append(view.publish)

        async def run() -> Client:
            async with Client(view.port) as c:
                await c.subscribe({"/pose", "/status", "/scene"})
                pacer.start()
                await c.pump(0.4)  # about 4 s of flight toward (7, 7, 7)
                await c.advertise_goal()
                await c.publish(b'{"x": 3, "y": 5, "z": 7}')  # inside the cylinder: refused
                await c.publish(
                    json.dumps(
                        dict(zip(("x", "y", "z", "yaw_rad"), new_goal, strict=True))
                    ).encode()
                )
                await c.pump(30.0, lambda: live.done)
                await asyncio.sleep(0.2)
                await c.pump(0.3)
                return c

        try:
            c = asyncio.run(run())
        finally:
            pacer.stop()
        assert view.accepted == 1 and view.rejections == {"refused": 1}
    assert [g.goal for g in live.goals] == [(*sc.goal.position_m, sc.goal.yaw_rad), new_goal]
    switched = live.goals[1].set_at_s
    assert 1.0 < switched < 12.0
    poses = [(t / 1e9, np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z]))
             for t, m in c.messages("/pose")]  # fmt: skip
    before = [p for t, p in poses if t <= switched]
    after = [p for t, p in poses if t > switched + 2.0]
    target = np.array(new_goal[:3])
    assert before and after
    assert np.linalg.norm(after[-1] - target) < 0.5 * np.linalg.norm(before[-1] - target)
    moved = [p for t, p in poses if switched + 1.0 < t < switched + 4.0]
    step = moved[-1] - moved[0]
    toward = target - moved[0]
    assert step @ toward > 0.7 * np.linalg.norm(step) * np.linalg.norm(toward)  # heading to it
    goal_shown = [e for _, u in c.messages("/scene") for e in u.entities if e.id == "goal"]
    last = goal_shown[-1].spheres[0].pose.position
    assert (last.x, last.y, last.z) == new_goal[:3]
    status = c.messages("/status")[-1][1]
    assert status["goal"]["x"] == new_goal[0] and status["goals_accepted"] == 1


def malformed(rng: random.Random, i: int) -> bytes:
    """The ``i``-th malformed goal payload (cycling through the kinds of wrong)."""
    good = {"x": rng.uniform(-5, 5), "y": rng.uniform(-5, 5), "z": rng.uniform(0, 5)}
    k = i % 14
    if k == 0:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))  # noise
    if k == 1:
        return json.dumps({**good, "x": float("nan")}).encode()
    if k == 2:
        return json.dumps({**good, "y": float("inf") * rng.choice([1, -1])}).encode()
    if k == 3:
        return json.dumps({**good, "z": rng.uniform(1.1e6, 1e300)}).encode()
    if k == 4:
        return json.dumps({**good, "x": rng.choice(["1", None, [1], {"v": 1}, True])}).encode()
    if k == 5:
        return json.dumps({**good, rng.choice(["w", "X", "yaw", "goal"]): 1}).encode()
    if k == 6:
        d = dict(good)
        del d[rng.choice(["x", "y", "z"])]
        return json.dumps(d).encode()
    if k == 7:
        return json.dumps([good["x"], good["y"], good["z"]]).encode()
    if k == 8:
        return b'{"x": 1, "y": 2, "z": 3, "pad": "' + b"a" * rng.randrange(1100, 70000) + b'"}'
    if k == 9:
        return b"[" * rng.randrange(500, 1000) + b"]" * rng.randrange(0, 1000)
    if k == 10:
        return json.dumps({**good, "yaw_rad": rng.choice([7.0, -100.0, 1e30])}).encode()
    if k == 11:
        return b'{"x": 1e999, "y": 0, "z": 1}'
    if k == 12:
        return b'{"x": ' + b"9" * rng.randrange(400, 900) + b', "y": 0, "z": 1}'
    return b'{"x": 1, "y": 2, "z": 3' + bytes([0xFF, 0xFE])  # cut and not UTF-8


def test_fuzzed_goals_leave_the_server_and_the_goal_alone(flight: Any) -> None:
    """1 400 malformed messages while the run publishes: all rejected and counted, the goal
    unchanged, the server still serving; a valid goal afterwards is taken."""
    goals = Goals()
    snaps = snapshots(flight)
    stop = threading.Event()
    published = []

    with LiveView(port=0, on_goal=goals, max_rate_hz=200) as view:

        def fly() -> None:
            i = 0
            while not stop.is_set():
                published.append(view.publish(snaps[i % len(snaps)]))
                i += 1
                time.sleep(0.001)

        flyer = threading.Thread(target=fly)
        flyer.start()
        n = 1400
        rng = random.Random(10)

        async def run() -> Client:
            async with Client(view.port) as c:
                await c.subscribe({"/status", "/pose"})
                await c.advertise_goal()
                for i in range(n):
                    await c.publish(malformed(rng, i))
                    if i % 50 == 0:
                        await asyncio.sleep(
                            0.005
                        )  # let the worker drain: reasons, not "queue full"
                assert await asyncio.to_thread(wait_for, lambda: view.rejected == n, 10.0)
                await c.publish(b'{"x": 1, "y": 2, "z": 3}')
                assert await asyncio.to_thread(wait_for, lambda: view.accepted == 1)
                c.received.clear()
                await c.pump(0.5, lambda: len(c.received) > 5)
                return c

        async def again() -> Client:  # a new client after the fuzzing one left
            async with Client(view.port) as c:
                await c.subscribe({"/pose"})
                await c.pump(1.0, lambda: len(c.received) > 5)
                return c

        try:
            c = asyncio.run(run())
            c2 = asyncio.run(again())
        finally:
            stop.set()
            flyer.join()
        assert len(c2.messages("/pose")) > 5
        assert flyer.is_alive() is False and sum(published) > 10
        assert goals.got == [(1.0, 2.0, 3.0, None)]
        reasons = view.rejections
        assert sum(reasons.values()) == n
        for reason in ("not finite", "not a number", "out of range", "unknown key",
                       "missing key", "oversize", "not JSON", "not a JSON object", "not UTF-8"):  # fmt: skip
            assert reasons.get(reason, 0) > 0, (reason, reasons)
        assert len(c.received) > 5  # still serving


def test_a_flood_is_dropped_with_a_count() -> None:
    """Goals faster than the run takes them: the queue stays bounded and the excess is
    counted as "queue full"; every message is either taken or counted."""
    goals = Goals(delay_s=0.002)
    n = 3000
    with LiveView(port=0, on_goal=goals) as view:

        async def run() -> None:
            async with Client(view.port) as c:
                await c.pump(0.2)
                await c.advertise_goal()
                for i in range(n):
                    await c.publish(json.dumps({"x": i, "y": 0, "z": 1}).encode())
                assert await asyncio.to_thread(
                    wait_for, lambda: view.accepted + view.rejected == n, 15.0
                )

        asyncio.run(run())
        assert view._queue.maxsize == fv.GOAL_QUEUE
        assert view.rejections.get("queue full", 0) > 0
        assert view.accepted == len(goals.got) == n - view.rejections["queue full"]
        xs = [g[0] for g in goals.got]
        assert xs == sorted(xs)  # taken in order


def test_other_channels_and_encodings_are_refused() -> None:
    """A /goal in another encoding and a channel on another topic are refused; their data never
    reach ``on_goal``."""
    goals = Goals()
    with LiveView(port=0, on_goal=goals) as view:

        async def run() -> None:
            async with Client(view.port) as c:
                await c.pump(0.2)
                await c.advertise_goal(cid=3, encoding="protobuf")
                await c.ws.send(json.dumps({"op": "advertise", "channels": [
                    {"id": 4, "topic": "/cmd", "encoding": "json", "schemaName": "x"}]}))  # fmt: skip
                await asyncio.sleep(0.1)
                for cid in (3, 4):
                    await c.publish(b'{"x": 1, "y": 2, "z": 3}', cid=cid)
                await asyncio.sleep(0.3)

        asyncio.run(run())
        assert goals.got == []
        r = view.rejections
        assert r["wrong encoding"] == 1 and r["unknown topic"] == 1
        assert r.get("unknown channel", 0) in (0, 2)  # the SDK may drop them first


def test_reconnect_gets_the_whole_scene(flight: Any) -> None:
    """A client that leaves and comes back (or a second one) receives the obstacles, the goal
    and every path chunk again."""
    snaps = snapshots(flight)
    with LiveView(port=0, path_step_m=0.001) as view:

        async def session(flown: list) -> Client:
            async with Client(view.port) as c:
                await c.subscribe({"/scene"})
                for s in flown:
                    view.publish(s, force=True)
                await c.pump(0.5)
                return c

        first = asyncio.run(session(snaps))
        second = asyncio.run(session(snaps[-1:]))  # where it is: the path does not grow

    def chunks(c: Client) -> dict[str, list]:
        out: dict[str, list] = {}
        for _, u in c.messages("/scene"):
            for e in u.entities:
                if e.id.startswith("path/"):
                    out[e.id] = [(p.x, p.y, p.z) for p in e.lines[0].points]
        return out

    a, b = chunks(first), chunks(second)
    assert len(a) >= 2 and set(a) <= set(b)
    for k in a:
        assert b[k][: len(a[k])] == a[k]
    ids = [e.id for _, u in second.messages("/scene") for e in u.entities]
    assert "obstacles" in ids and "goal" in ids
    joined = [p for k in sorted(b, key=lambda s: int(s.split("/")[1])) for p in b[k]]
    steps = np.linalg.norm(np.diff(np.array(joined), axis=0), axis=1)
    assert np.all(steps < 0.05)  # an unbroken strip: chunks share their joining points


def test_path_is_bounded() -> None:
    """The path keeps at most ``max_path_chunks`` chunks: the oldest are deleted."""
    with LiveView(port=0, path_step_m=0.01, max_path_chunks=3) as view:

        async def run() -> Client:
            async with Client(view.port) as c:
                await c.subscribe({"/scene"})
                for i in range(1000):
                    st = np.zeros(14)
                    st[0] = 0.02 * i
                    view.publish(Snapshot(
                        0.01 * i, st, np.zeros(4), np.zeros(4), math.inf, math.inf,
                        (0.0, 0.0, 1.0, 0.0), np.zeros(0, np.int64), np.zeros((0, 16)), 0.3,
                        1.5, None, "completed", "model", "t"), force=True)  # fmt: skip
                await c.pump(1.0)
                return c

        c = asyncio.run(run())
        assert len(view._path) <= 3
    deleted = [d.id for _, u in c.messages("/scene") for d in u.deletions if d.id]
    made = {e.id for _, u in c.messages("/scene") for e in u.entities if e.id.startswith("path/")}
    assert len(made) == 1 + math.ceil((1000 - fv.PATH_CHUNK) / (fv.PATH_CHUNK - 1))
    assert set(deleted) == made - {f"path/{k}" for k in range(len(made) - 3, len(made))}


def test_publishing_is_throttled(flight: Any) -> None:
    """``publish`` sends at most ``max_rate_hz`` per second of wall time however often called."""
    snaps = snapshots(flight)
    with LiveView(port=0, max_rate_hz=20) as view:
        t0 = time.monotonic()
        sent = sum(view.publish(snaps[i % len(snaps)]) for i in range(20000))
        elapsed = time.monotonic() - t0
        assert 1 <= sent <= 20 * elapsed + 1
        assert view.published == sent


def test_port_in_use_is_one_clear_error() -> None:
    """A port already taken gives one InputError line naming the address."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(InputError) as err:
            LiveView(port=port)
    msg = err.value.message
    assert "\n" not in msg and f"127.0.0.1:{port}" in msg and msg.startswith("--foxglove")
    with LiveView(port=0) as a, pytest.raises(InputError):
        LiveView(port=a.port)


def test_disconnects_do_not_stop_publishing(flight: Any) -> None:
    """Clients that connect and drop abruptly, again and again, leave the view publishing."""
    snaps = snapshots(flight)
    with LiveView(port=0) as view:

        async def churn() -> None:
            for _ in range(5):
                c = Client(view.port)
                await c.__aenter__()
                await c.subscribe({"/pose", "/scene"})
                view.publish(snaps[0], force=True)
                c.ws.transport.abort()  # no close handshake
            async with Client(view.port) as c:
                await c.subscribe({"/pose"})
                view.publish(snaps[1], force=True)
                await c.pump(1.0, lambda: bool(c.received))
                assert c.messages("/pose")

        asyncio.run(churn())
        assert view.published == 6
        assert wait_for(lambda: view.clients == 0)  # the dropped ones are forgotten


def test_layout_opens_the_right_panels() -> None:
    """The shipped layout: every panel placed and configured, reading only the view's topics
    and the status' fields, its goal preset a goal the view accepts."""
    from pathlib import Path

    layout = json.loads((Path(__file__).parents[2] / "docs/foxglove/quadfield.json").read_text())
    configs = layout["configById"]

    def placed(node: Any) -> list[str]:
        return [node] if isinstance(node, str) else placed(node["first"]) + placed(node["second"])

    panels = placed(layout["layout"])
    assert sorted(panels) == sorted(configs)
    assert {p.split("!")[0] for p in panels} == {"3D", "Plot", "RawMessages", "Publish"}
    three_d = next(c for k, c in configs.items() if k.startswith("3D!"))
    assert {"/scene", "/pose", "/scan"} <= set(three_d["topics"]) <= TOPICS
    assert three_d["followTf"] == "base_link"
    fields = set(fv.STATUS_JSON_SCHEMA["properties"])
    plotted = [p["value"] for k, c in configs.items() if k.startswith("Plot!") for p in c["paths"]]
    assert any("clearance_m" in v for v in plotted) and any("position_m" in v for v in plotted)
    for value in plotted:
        topic, path = value.split(".", 1)
        assert topic == "/status" and path.split("[")[0].split(".")[0] in fields
    raw = next(c for k, c in configs.items() if k.startswith("RawMessages!"))
    assert raw["topicPath"] == "/status"
    publish = next(c for k, c in configs.items() if k.startswith("Publish!"))
    assert publish["topicName"] == fv.GOAL_TOPIC and publish["datatype"] == "quadfield.Goal"
    assert check_goal_payload(publish["value"].encode()) == (7.0, 7.0, 7.0, 0.0)


# -- pure parts ------------------------------------------------------------------------------


@given(
    st.floats(-1e6, 1e6), st.floats(-1e6, 1e6), st.floats(-1e6, 1e6),
    st.one_of(st.none(), st.floats(-2 * math.pi, 2 * math.pi)),
)  # fmt: skip
@settings(max_examples=200, deadline=None)
def test_valid_goal_payloads_round_trip(x: float, y: float, z: float, yaw: float | None) -> None:
    """Every goal inside the limits is read back exactly (yaw None when left out)."""
    obj: dict[str, float] = {"x": x, "y": y, "z": z}
    if yaw is not None:
        obj["yaw_rad"] = yaw
    assert check_goal_payload(json.dumps(obj).encode()) == (x, y, z, yaw)


@given(st.dictionaries(st.text(max_size=8), st.floats(allow_nan=True) | st.integers() | st.text()))
@settings(max_examples=300, deadline=None)
def test_goal_payloads_outside_the_schema_are_refused(obj: dict) -> None:
    """A dict is accepted only when it is exactly a goal of the schema."""
    keys_ok = {"x", "y", "z"} <= set(obj) <= {"x", "y", "z", "yaw_rad"}
    values_ok = keys_ok and all(
        isinstance(v, int | float) and math.isfinite(v)
        and abs(v) <= (2 * math.pi if k == "yaw_rad" else 1e6)
        for k, v in obj.items()
    )  # fmt: skip
    payload = json.dumps(obj).encode()
    if values_ok and len(payload) <= fv.MAX_GOAL_BYTES:
        assert check_goal_payload(payload)[:3] == (obj["x"], obj["y"], obj["z"])
    else:
        with pytest.raises(ValueError):
            check_goal_payload(payload)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("127.0.0.1:8765", ("127.0.0.1", 8765)),
        ("0.0.0.0:9000", ("0.0.0.0", 9000)),
        ("localhost", ("localhost", 8765)),
        (":9001", ("127.0.0.1", 9001)),
        ("[::1]:8766", ("::1", 8766)),
    ],
)
def test_parse_address(text: str, expected: tuple) -> None:
    """HOST:PORT forms."""
    assert parse_address(text) == expected


@pytest.mark.parametrize("text", ["", "a b:1", "host:99999", "host:port", "1.2.3.4:-1", "h:1:2"])
def test_parse_address_refuses(text: str) -> None:
    """Anything else is one InputError line."""
    with pytest.raises(InputError) as err:
        parse_address(text)
    assert "\n" not in err.value.message


unit = st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1)
coord = st.floats(-5, 5)
size = st.floats(0.1, 3)


@st.composite
def obstacle(draw: Any) -> tuple[int, np.ndarray]:
    """One obstacle of any kind, any orientation."""
    kind = draw(st.sampled_from(["sphere", "cylinder", "icylinder", "box", "half", "capsule"]))
    c = [draw(coord) for _ in range(3)]
    if kind == "sphere":
        return shapes.row_for_sphere(c, draw(size))
    if kind in ("cylinder", "icylinder"):
        half = draw(size) if kind == "cylinder" else math.inf
        return shapes.row_for_cylinder(c, draw(unit), draw(size), half)
    if kind == "box":
        a = np.array(draw(unit))
        a /= np.linalg.norm(a)
        angle = draw(st.floats(0, math.pi))
        K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        R = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
        return shapes.row_for_box(c, [draw(size), draw(size), draw(size)], R)
    if kind == "half":
        return shapes.row_for_halfspace(c, draw(unit))
    return shapes.row_for_capsule(c, [draw(coord) for _ in range(3)], draw(size))


def decoded_entity(prims: dict) -> Any:
    """The primitives as a client sees them: a SceneEntity encoded by the SDK, decoded with the
    schema it ships."""
    from foxglove import messages as fm

    schema = fm.SceneEntity.get_schema()
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(bytes(schema.data)).file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    return cls.FromString(fm.SceneEntity(id="o", **prims).encode())


def surface_points(prim: Any, kind: str, rng: np.random.Generator) -> np.ndarray:
    """Points on a decoded primitive's surface (world frame), from its pose and size."""
    sx, sy, sz = prim.size.x, prim.size.y, prim.size.z
    n = 64
    if kind == "sphere":
        u = rng.normal(size=(n, 3))
        local = u / np.linalg.norm(u, axis=1)[:, None] * sx / 2
    elif kind == "cylinder":  # the lateral surface
        a = rng.uniform(0, 2 * math.pi, n)
        local = np.stack(
            [sx / 2 * np.cos(a), sy / 2 * np.sin(a), rng.uniform(-sz / 2, sz / 2, n)], 1
        )
        if sz >= fv.INFINITE_LENGTH_M:
            local[:, 2] /= 10  # near the centre: the whole length is drawn, keep the check local
    else:  # a cube: points on its faces (the top face only for a thin slab)
        local = rng.uniform(-0.5, 0.5, (n, 3)) * [sx, sy, sz]
        if sz < 0.05:
            local[:, 2] = sz / 2
            local[:, :2] /= 20
        else:
            axis = rng.integers(0, 3, n)
            local[np.arange(n), axis] = (
                np.sign(rng.uniform(-1, 1, n)) * np.array([sx, sy, sz])[axis] / 2
            )
    R = quat_matrix(prim.pose.orientation)
    p = prim.pose.position
    return local @ R.T + [p.x, p.y, p.z]


@given(st.lists(obstacle(), min_size=1, max_size=4), st.floats(0, 1))
@settings(max_examples=80, deadline=None)
def test_obstacle_primitives_lie_on_the_surfaces(obs: list, grow: float) -> None:
    """Points on every drawn primitive's surface are at distance ``grow`` from the obstacle it
    draws, by ``world.shapes``' exact signed distance (a capsule's end spheres: at most grow;
    grown boxes and finite cylinders, whose edges stay sharp: between grow and grow * sqrt 3)."""
    kinds, data = shapes.world_from_shapes(obs)
    prims = decoded_entity(fv.obstacle_primitives(kinds, data, (1, 1, 1, 1), grow))
    rng = np.random.default_rng(0)
    n_capsules = sum(
        1 for i, k in enumerate(kinds.tolist())
        if k == shapes.CAPSULE and np.linalg.norm(data[i, 3:6] - data[i, :3]) > 0
    )  # fmt: skip
    n_drawn = len(prims.spheres) + len(prims.cylinders) + len(prims.cubes)
    assert n_drawn == len(kinds) + 2 * n_capsules  # a capsule: a cylinder and two spheres
    # per obstacle alone: each primitive's points are exactly at grow from its own obstacle
    for i, k in enumerate(kinds.tolist()):
        one = decoded_entity(
            fv.obstacle_primitives(kinds[i : i + 1], data[i : i + 1], (1, 1, 1, 1), grow)
        )
        for kind, group in (("cylinder", one.cylinders), ("sphere", one.spheres)):
            for prim in group:
                pts = surface_points(prim, kind, rng)
                d = np.array([shapes.distance_to(kinds, data, i, *p)[0] for p in pts])
                if k == shapes.CAPSULE and kind == "sphere":  # the outer half is on the surface
                    assert np.all(d <= grow + 1e-9) and np.isclose(d.max(), grow, atol=1e-9)
                elif k == shapes.CYLINDER and math.isfinite(data[i, 7]):  # grown caps: rims round
                    assert np.all(d >= grow - 1e-9) and np.all(d <= grow * math.sqrt(2) + 1e-9)
                else:
                    assert np.allclose(d, grow, atol=1e-9)
        for prim in one.cubes:
            pts = surface_points(prim, "cube", rng)
            d = np.array([shapes.distance_to(kinds, data, i, *p)[0] for p in pts])
            if k == shapes.HALFSPACE:
                assert np.allclose(d, grow, atol=1e-9)
            else:
                assert np.all(d >= grow - 1e-9) and np.all(d <= grow * math.sqrt(3) + 1e-9)
