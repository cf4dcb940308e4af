"""ROS 2 bags (``quadfield.io.bag``): what a bag holds, read back by two readers.

Every bag here is read with ``rosbags`` and with the ``mcap`` reader (its messages decoded
by rosbags' own CDR code, not ours): the topics, types, counts and stamps are the run's, and
the values match its trajectory to float precision (the odometry quaternion gives the rows'
R_WB, its twist is R_WB^T v and the body rates, the scans are the ScanLog's ranges, the
markers lie on the obstacles' surfaces). ``BagWriter`` records goal and world changes;
targets are refused as documented; Ctrl-C keeps a live recording and leaves no file from
``write_bag``; ``quadfield run --bag`` and ``quadfield bag-info`` do what they say.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadfield.errors import InputError
from quadfield.io import bag
from quadfield.live.snapshot import ScanFrame, Snapshot
from quadfield.model import quaternions
from quadfield.model.frames import rotation_WB
from quadfield.scenario.loader import load_scenario
from quadfield.sim.simulation import simulate
from quadfield.world import shapes

rosbags_typesys = pytest.importorskip("rosbags.typesys")
from mcap.reader import make_reader  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402

TYPESTORES = {
    "jazzy": rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY),
    "humble": rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_HUMBLE),
}
TS = TYPESTORES["jazzy"]
TICK_TOPICS = ("/odom", "/tf", "/quadfield/inputs", "/quadfield/rotor_forces")
ANGLE = st.floats(-math.pi, math.pi)
PITCH = st.floats(-1.5, 1.5)
FINITE = st.floats(-50, 50)


# ---------------------------------------------------------------------------------------------
# helpers


def read_raw(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """topic -> [(log time ns, raw CDR)] in time order, through rosbags."""
    out: dict[str, list] = {}
    with Reader(path) as reader:
        for conn in reader.connections:
            assert bag.TOPICS[conn.topic] == conn.msgtype
            out[conn.topic] = []
        for conn, stamp, data in reader.messages():
            out[conn.topic].append((stamp, bytes(data)))
    return out


def read_rosbags(path: Path) -> dict[str, list[tuple[int, object]]]:
    """topic -> [(log time ns, decoded message)] in time order, through rosbags."""
    return {
        topic: [(s, TS.deserialize_cdr(d, bag.TOPICS[topic])) for s, d in messages]
        for topic, messages in read_raw(path).items()
    }


def read_mcap(path: Path) -> tuple[dict[str, str], dict[str, list[tuple[int, bytes]]]]:
    """(topic -> schema name, topic -> [(log time ns, raw CDR)]) through the mcap reader."""
    types: dict[str, str] = {}
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            assert schema is not None and schema.encoding == "ros2msg"
            assert channel.message_encoding == "cdr"
            types[channel.topic] = schema.name
            out.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
    return types, out


def matrix_of(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion x, y, z, w (the textbook formula)."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat(msg_q: object) -> np.ndarray:
    return np.array([msg_q.x, msg_q.y, msg_q.z, msg_q.w])  # type: ignore[attr-defined]


def vec(v: object) -> np.ndarray:
    return np.array([v.x, v.y, v.z])  # type: ignore[attr-defined]


def stamp_s(header: object) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9  # type: ignore[attr-defined]


ALL_KINDS = [
    {"type": "sphere", "center_m": [3.0, -3.0, 7.0], "radius_m": 0.5},
    {"type": "cylinder", "center_m": [3.0, 5.0], "radius_m": 1.0},
    {"type": "cylinder", "center_m": [-3.0, 3.0, 7.0], "radius_m": 0.4, "axis": [1.0, 0.0, 0.0],
     "length_m": 2.0},
    {"type": "box", "center_m": [5.0, 0.0, 3.0], "size_m": [1.0, 2.0, 0.5], "yaw_rad": 0.6},
    {"type": "capsule", "a_m": [-2.0, -2.0, 2.0], "b_m": [-2.0, -4.0, 3.0], "radius_m": 0.3},
    {"type": "halfspace", "point_m": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
]  # fmt: skip


@pytest.fixture(scope="module")
def exact_run():
    """3 s of report Sim 1 with every obstacle kind, exact sensing."""
    sc = load_scenario("report-sim1").with_overrides({"duration_s": 3.0, "obstacles": ALL_KINDS})
    return simulate(sc, "model")


@pytest.fixture(scope="module")
def ring_run():
    """3 s with a 72-ray ring at 10 Hz, every scan kept, noisy and with dropouts."""
    sc = load_scenario("report-sim1").with_overrides(
        {
            "duration_s": 3.0,
            "sensing": "laser",
            "laser": {"pattern": "ring", "horizontal_rays": 72, "max_range_m": 6.0,
                      "noise_std_m": 0.01, "dropout_probability": 0.2, "keep_scans": 1000},
        }
    )  # fmt: skip
    return simulate(sc, "model")


@pytest.fixture(scope="module")
def block_run():
    """2 s with a 16 x 5 block over 3 x 1.2 rad."""
    sc = load_scenario("report-sim1").with_overrides(
        {
            "duration_s": 2.0,
            "sensing": "laser",
            "laser": {"pattern": "block", "horizontal_rays": 16, "vertical_rays": 5,
                      "horizontal_fov_rad": 3.0, "vertical_fov_rad": 1.2, "max_range_m": 8.0,
                      "keep_scans": 1000},
        }
    )  # fmt: skip
    return simulate(sc, "model")


# ---------------------------------------------------------------------------------------------
# geometry and encoding, over many members


@settings(max_examples=300, deadline=None)
@given(ANGLE, PITCH, ANGLE)
def test_quaternion_is_the_rotation_of_the_angles(phi, theta, psi):
    q = quaternions.quaternion_from_rpy(phi, theta, psi)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(matrix_of(q), rotation_WB(phi, theta, psi), atol=1e-14)
    # angles compared on the circle: -pi and pi (to rounding) are one yaw
    back = np.asarray(quaternions.rpy_from_quaternion(q))
    gap = np.angle(np.exp(1j * (back - np.array([phi, theta, psi]))))
    np.testing.assert_allclose(gap, 0.0, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(ANGLE, PITCH, ANGLE, FINITE, FINITE, FINITE)
def test_body_velocity_is_the_transposed_rotation(phi, theta, psi, vx, vy, vz):
    v = np.array([vx, vy, vz])
    expected = rotation_WB(phi, theta, psi).T @ v
    np.testing.assert_allclose(bag.body_velocity([phi, theta, psi], v), expected, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(ANGLE, PITCH, ANGLE)
def test_matrix_quaternion_and_z_axis(phi, theta, psi):
    R = rotation_WB(phi, theta, psi)
    np.testing.assert_allclose(matrix_of(quaternions.quaternion_from_matrix(R)), R, atol=1e-12)
    axis = R[:, 0]
    np.testing.assert_allclose(matrix_of(quaternions.quaternion_z_to(axis))[:, 2], axis, atol=1e-12)
    np.testing.assert_allclose(
        matrix_of(quaternions.quaternion_z_to(-axis))[:, 2], -axis, atol=1e-12
    )


def test_z_axis_onto_minus_z():
    np.testing.assert_allclose(matrix_of(quaternions.quaternion_z_to([0, 0, -1]))[:, 2], [0, 0, -1])


def _roundtrip(cdr: object, msgtype: str, distro: str = "jazzy") -> object:
    """Our bytes decoded by rosbags, encoded again by rosbags: the same bytes."""
    store = TYPESTORES[distro]
    data = cdr.bytes()  # type: ignore[attr-defined]
    msg = store.deserialize_cdr(data, msgtype)
    assert bytes(store.serialize_cdr(msg, msgtype)) == data
    return msg


@settings(max_examples=100, deadline=None)
@given(
    st.floats(0, 2e9), st.lists(FINITE, min_size=13, max_size=13),
    st.lists(st.floats(-1e6, 1e6), min_size=4, max_size=4),
)  # fmt: skip
def test_fixed_messages_decode_as_rosbags_does(t, values, inputs):
    ns = int(bag.stamp_ns(t))
    odom = _roundtrip(bag.encode_odometry(ns, values[:7], values[7:]), "nav_msgs/msg/Odometry")
    assert odom.header.stamp.sec * 10**9 + odom.header.stamp.nanosec == ns
    assert (odom.header.frame_id, odom.child_frame_id) == ("world", "base_link")
    assert vec(odom.pose.pose.position).tolist() == values[:3]
    assert vec(odom.twist.twist.angular).tolist() == values[10:13]
    tf = _roundtrip(
        bag.encode_tf(ns, [("world", "base_link", values[:7])]), "tf2_msgs/msg/TFMessage"
    )
    assert quat(tf.transforms[0].transform.rotation).tolist() == values[3:7]
    arr = _roundtrip(
        bag.encode_float64_array("U1,U2,U3,U4", inputs), "std_msgs/msg/Float64MultiArray"
    )
    assert arr.data.tolist() == inputs and arr.layout.dim[0].label == "U1,U2,U3,U4"
    assert _roundtrip(bag.encode_float64(values[0]), "std_msgs/msg/Float64").data == values[0]
    pose = _roundtrip(
        bag.encode_pose_stamped(ns, "world", values[:7]), "geometry_msgs/msg/PoseStamped"
    )
    assert vec(pose.pose.position).tolist() == values[:3]


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 200), st.integers(0, 2**32 - 1), st.floats(1e-3, 2e9))
def test_tick_blocks_equal_one_message_at_a_time(n, seed, span):
    """The vectorised per-tick encoding gives, row by row, the bytes of the plain encoders."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, span, n))
    states = rng.normal(0, 20, (n, 12))
    states[:, 3:6] = rng.uniform(-1.5, 1.5, (n, 3))
    inputs, forces, rho = states[:, :4] * 2, states[:, 4:8] * 3, states[:, 8]
    rho[rng.random(n) < 0.2] = math.inf
    blocks = bag.tick_messages(t, states, inputs, forces, rho)
    for i in range(n):
        ns = int(bag.stamp_ns(t[i]))
        q = quaternions.quaternion_from_rpy(*states[i, 3:6])
        pose = np.concatenate([states[i, :3], q])
        twist = np.concatenate([bag.body_velocity(states[i, 3:6], states[i, 6:9]), states[i, 9:12]])
        assert blocks["/odom"][i].tobytes() == bag.encode_odometry(ns, pose, twist).bytes()
        tf = bag.encode_tf(ns, [("world", "base_link", pose)]).bytes()
        assert blocks["/tf"][i].tobytes() == tf
        assert blocks["/quadfield/clearance"][i].tobytes() == bag.encode_float64(rho[i]).bytes()


def _ring_frame(n: int, fov: float, ranges: np.ndarray) -> ScanFrame:
    from quadfield.sensors.laser import ray_directions_B

    return ScanFrame(1.5, np.zeros(3), np.zeros(3), ranges, ray_directions_B(n, 1, fov, 0.0),
                     "ring", n, 1, fov, 0.0, 0.1, 10.0)  # fmt: skip


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 400), st.floats(0.1, 2 * math.pi), st.booleans(), st.data())
def test_laser_scan_angles_are_the_rays(n, fov, full_turn, data):
    """angle_min + k * angle_increment is ray k's azimuth, for any ring."""
    fov = 2 * math.pi if full_turn else fov
    ranges = np.array(
        data.draw(
            st.lists(st.one_of(st.floats(0.1, 10), st.just(math.inf)), min_size=n, max_size=n)
        )
    )
    frame = _ring_frame(n, fov, ranges)
    geometry = bag.ring_geometry(frame, 10.0)
    msg = _roundtrip(bag.encode_laser_scan(15, frame, geometry), "sensor_msgs/msg/LaserScan")
    azimuth = np.arctan2(frame.dirs_B[:, 1], frame.dirs_B[:, 0])
    expected = geometry[0] + geometry[2] * np.arange(n)
    np.testing.assert_allclose(np.angle(np.exp(1j * (expected - azimuth))), 0, atol=1e-9)
    assert msg.angle_max == pytest.approx(expected[-1], abs=1e-6)
    assert msg.scan_time == pytest.approx(0.1)
    assert msg.ranges.tolist() == ranges.astype(np.float32).tolist()
    assert (msg.range_min, msg.range_max, msg.header.frame_id) == (np.float32(0.1), 10.0, "laser")


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.sampled_from(["sphere", "cylinder", "box", "halfspace", "capsule"]),
                       st.lists(st.floats(-5, 5), min_size=6, max_size=6),
                       st.floats(0.1, 2), st.booleans(), ANGLE, PITCH, ANGLE),
             min_size=0, max_size=6),
    st.sampled_from(["jazzy", "humble"]),
)  # fmt: skip
def test_markers_lie_on_the_obstacles(specs, distro):
    """Each marker's own geometry (pose and scale, read back by rosbags) puts its surface
    points on the obstacle: world.shapes' signed distance is 0 there (within 1e-9 m)."""
    rows = []
    for kind, v, size, infinite, a, b, c in specs:
        R = rotation_WB(a, b, c)
        if kind == "sphere":
            rows.append(shapes.row_for_sphere(v[:3], size))
        elif kind == "cylinder":
            rows.append(
                shapes.row_for_cylinder(v[:3], R[:, 0], size, math.inf if infinite else size * 1.5)
            )
        elif kind == "box":
            rows.append(shapes.row_for_box(v[:3], [size, size / 2, size * 1.3], R))
        elif kind == "halfspace":
            rows.append(shapes.row_for_halfspace(v[:3], R[:, 2]))
        else:
            rows.append(shapes.row_for_capsule(v[:3], v[3:], size))
    kinds, data = (
        shapes.world_from_shapes(rows) if rows else (np.zeros(0, np.int64), np.zeros((0, 16)))
    )
    msg = _roundtrip(bag.encode_marker_array(7, bag.obstacle_markers(kinds, data)),
                     "visualization_msgs/msg/MarkerArray", distro)  # fmt: skip
    assert msg.markers[0].action == 3  # DELETEALL first
    by_obstacle: dict[int, list] = {}
    for m in msg.markers[1:]:
        by_obstacle.setdefault(m.id // 3, []).append(m)
        assert (m.header.frame_id, m.ns, m.action) == ("world", "obstacles", 0)
    assert sorted(by_obstacle) == list(range(len(rows)))
    for i, markers in by_obstacle.items():
        for m in markers:
            c, Rm, s = vec(m.pose.position), matrix_of(quat(m.pose.orientation)), vec(m.scale) / 2
            if m.type == 1:  # cube: its corners (a half-space: its top face's corners)
                signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
                if kinds[i] == shapes.HALFSPACE:
                    signs = signs[signs[:, 2] > 0]
                points = c + (signs * s) @ Rm.T
            elif m.type == 2:  # sphere: points on it (a capsule's end: its outer pole)
                points = c + s[0] * np.eye(3) @ Rm.T
                if kinds[i] == shapes.CAPSULE:
                    a_end, b_end = data[i, 0:3], data[i, 3:6]
                    pole = (c - (b_end if m.id % 3 == 1 else a_end)) if m.id % 3 else None
                    if pole is not None and np.linalg.norm(pole) > 0:
                        points = [c + s[0] * pole / np.linalg.norm(pole)]
            else:  # cylinder: rim points of both ends (an infinite one: its middle ring)
                ends = (
                    [0.0]
                    if kinds[i] == shapes.CYLINDER and not math.isfinite(data[i, 7])
                    else [-1, 1]
                )
                ring = [[math.cos(a) * s[0], math.sin(a) * s[1], e * s[2]]
                        for a in np.linspace(0, 2 * math.pi, 7) for e in ends]  # fmt: skip
                points = c + np.array(ring) @ Rm.T
            for p in points:
                assert shapes.distance_to(kinds, data, i, *p)[0] == pytest.approx(0.0, abs=1e-9)


# ---------------------------------------------------------------------------------------------
# a finished run


def _check_run_bag(result, path: Path) -> dict:
    """The checks every run's bag passes; returns the rosbags view."""
    rows = result.rows
    n = rows.shape[0]
    msgs = read_rosbags(path)
    types, raw = read_mcap(path)
    assert raw == read_raw(path)  # both readers: the same messages at the same times
    assert types == {topic: bag.TOPICS[topic] for topic in raw}
    for topic in (*TICK_TOPICS, "/quadfield/clearance"):
        assert len(msgs[topic]) == n
        assert [s for s, _ in msgs[topic]] == [round(t * 1e9) for t in rows[:, 0]]
    assert len(msgs["/tf_static"]) == len(msgs["/goal"]) == len(msgs["/obstacles"]) == 1
    odom = [m for _, m in msgs["/odom"]]
    t = np.array([stamp_s(m.header) for m in odom])
    np.testing.assert_allclose(t, rows[:, 0], atol=1e-9, rtol=0)
    position = np.array([vec(m.pose.pose.position) for m in odom])
    assert np.array_equal(position, rows[:, 1:4])  # float64, bit for bit
    for i in range(0, n, max(1, n // 50)):
        phi, theta, psi = rows[i, 4:7]
        R = rotation_WB(phi, theta, psi)
        np.testing.assert_allclose(matrix_of(quat(odom[i].pose.pose.orientation)), R, atol=1e-14)
        np.testing.assert_allclose(
            vec(odom[i].twist.twist.linear), R.T @ rows[i, 7:10], atol=1e-13, rtol=1e-13
        )
        assert vec(odom[i].twist.twist.angular).tolist() == rows[i, 10:13].tolist()
    rpy = quaternions.rpy_from_quaternion(np.array([quat(m.pose.pose.orientation) for m in odom]))
    np.testing.assert_allclose(rpy, rows[:, 4:7], atol=1e-12)
    tf = [m.transforms[0] for _, m in msgs["/tf"]]
    assert {(x.header.frame_id, x.child_frame_id) for x in tf} == {("world", "base_link")}
    assert np.array_equal(np.array([vec(x.transform.translation) for x in tf]), rows[:, 1:4])
    static = msgs["/tf_static"][0][1].transforms[0]
    assert (static.header.frame_id, static.child_frame_id) == ("base_link", "laser")
    assert vec(static.transform.translation).tolist() == [0, 0, 0]
    assert quat(static.transform.rotation).tolist() == [0, 0, 0, 1]
    inputs = np.array([m.data for _, m in msgs["/quadfield/inputs"]])
    assert np.array_equal(inputs, rows[:, [13, 15, 16, 17]])  # U1, U2, U3, U4
    forces = np.array([m.data for _, m in msgs["/quadfield/rotor_forces"]])
    assert np.array_equal(forces, rows[:, 19:23])
    assert msgs["/quadfield/rotor_forces"][0][1].layout.dim[0].label == "F1,F2,F3,F4"
    rho = np.array([m.data for _, m in msgs["/quadfield/clearance"]])
    assert np.array_equal(rho, rows[:, 18])
    goal = msgs["/goal"][0][1]
    sc = result.scenario
    assert vec(goal.pose.position).tolist() == list(sc.goal.position_m)
    np.testing.assert_allclose(
        matrix_of(quat(goal.pose.orientation)), rotation_WB(0, 0, sc.goal.yaw_rad), atol=1e-15
    )
    return msgs


def test_exact_run_bag(exact_run, tmp_path):
    path = bag.write_bag(exact_run, tmp_path / "run.mcap")
    msgs = _check_run_bag(exact_run, path)
    assert "/scan" not in msgs and "/scan/points" not in msgs
    markers = msgs["/obstacles"][0][1].markers
    # the scenario's own numbers, not world rows: sphere, two cylinders, box, capsule (3), floor
    assert [m.type for m in markers] == [1, 2, 3, 3, 1, 3, 2, 2, 1]
    sphere, infinite, finite, box = markers[1:5]
    assert vec(sphere.pose.position).tolist() == [3, -3, 7] and vec(sphere.scale).tolist() == [
        1,
        1,
        1,
    ]
    assert vec(infinite.scale).tolist() == [2, 2, bag.DISPLAY_LENGTH_M]
    assert vec(infinite.pose.position)[:2].tolist() == [3, 5]
    assert vec(finite.scale).tolist() == [0.8, 0.8, 2.0]
    np.testing.assert_allclose(
        np.abs(matrix_of(quat(finite.pose.orientation))[:, 2]), [1, 0, 0], atol=1e-15
    )
    np.testing.assert_allclose(vec(box.scale), [1, 2, 0.5], rtol=1e-15)
    np.testing.assert_allclose(
        matrix_of(quat(box.pose.orientation)), rotation_WB(0, 0, 0.6), atol=1e-14
    )
    floor = markers[8]
    np.testing.assert_allclose(vec(floor.pose.position), [0, 0, -bag.HALFSPACE_THICKNESS_M / 2])


def test_ring_run_bag(ring_run, tmp_path):
    path = bag.write_bag(ring_run, tmp_path / "ring.mcap")
    msgs = _check_run_bag(ring_run, path)
    log = ring_run.scans
    scans = msgs["/scan"]
    assert len(scans) == len(log.t) == 31
    assert [s for s, _ in scans] == [round(t * 1e9) for t in log.t]
    for (_, m), ranges in zip(scans, log.ranges, strict=True):
        assert m.header.frame_id == "laser"
        assert m.ranges.tolist() == ranges.astype(np.float32).tolist()  # inf where none
    assert np.isinf(log.ranges).any() and np.isfinite(log.ranges).any()
    assert scans[0][1].scan_time == pytest.approx(0.1)


def test_block_run_bag(block_run, tmp_path):
    path = bag.write_bag(block_run, tmp_path / "block.mcap")
    msgs = _check_run_bag(block_run, path)
    log = block_run.scans
    clouds = msgs["/scan/points"]
    assert "/scan" not in msgs and len(clouds) == len(log.t) == 21
    for (_, m), ranges in zip(clouds, log.ranges, strict=True):
        assert (m.height, m.width, m.point_step) == (5, 16, 12)
        assert [(f.name, f.offset, f.datatype) for f in m.fields] == [
            ("x", 0, 7),
            ("y", 4, 7),
            ("z", 8, 7),
        ]
        points = np.frombuffer(m.data.tobytes(), dtype="<f4").reshape(-1, 3)
        with np.errstate(invalid="ignore"):
            expected = (log.dirs_B * ranges[:, None]).astype(np.float32)
        expected[~np.isfinite(ranges)] = np.nan
        np.testing.assert_array_equal(points, expected)


def test_decimated_and_humble(exact_run, tmp_path):
    path = bag.write_bag(exact_run, tmp_path / "every.mcap", every=7, distro="humble")
    info = bag.bag_info(path)
    counts = {t.topic: t.messages for t in info.topics}
    assert counts["/odom"] == len(exact_run.rows[::7])
    with Reader(path) as reader:
        store = TYPESTORES["humble"]
        for conn, _, data in reader.messages():
            if conn.topic == "/obstacles":
                assert len(store.deserialize_cdr(data, conn.msgtype).markers) == 9


def test_fast_records_write_the_same_bag(ring_run, tmp_path, monkeypatch):
    fast = bag.write_bag(ring_run, tmp_path / "fast.mcap")
    monkeypatch.setattr(bag, "FAST_RECORDS", False)
    slow = bag.write_bag(ring_run, tmp_path / "slow.mcap")
    assert read_mcap(fast) == read_mcap(slow)


# ---------------------------------------------------------------------------------------------
# a live recording


def snapshots_of(result) -> list[Snapshot]:
    """The snapshots a live run of ``result`` would have handed its recorders."""
    sc = result.scenario
    goal = (*sc.goal.position_m, sc.goal.yaw_rad)
    kinds, data = result.world
    scans = list(bag.result_scans(result))
    snaps, k = [], -1
    for row in result.rows:
        while k + 1 < len(scans) and scans[k + 1].t_s <= row[0] + 1e-12:
            k += 1
        snaps.append(
            Snapshot(float(row[0]), row[1:15].copy(), row[[13, 15, 16, 17]], row[19:23],
                     float(row[18]), float(row[24]), goal, kinds, data, 0.5, 3.0,
                     scans[k] if k >= 0 else None, "completed", "model", sc.name)
        )  # fmt: skip
    return snaps


def test_live_recording_equals_the_finished_run(ring_run, tmp_path):
    live = tmp_path / "live.mcap"
    with bag.BagWriter(live, scan_rate_hz=10.0) as writer:
        for snap in snapshots_of(ring_run):
            writer.write(snap)
    offline = bag.write_bag(ring_run, tmp_path / "offline.mcap")
    (live_types, live_raw), (types, raw) = read_mcap(live), read_mcap(offline)
    assert live_types == types
    for topic in raw:  # the same messages; odometry and transforms to the last bits
        assert [s for s, _ in live_raw[topic]] == [s for s, _ in raw[topic]]
        if topic not in ("/odom", "/tf"):
            assert live_raw[topic] == raw[topic]
    for topic in ("/odom", "/tf"):
        a = [TS.deserialize_cdr(d, types[topic]) for _, d in live_raw[topic]]
        b = [TS.deserialize_cdr(d, types[topic]) for _, d in raw[topic]]
        if topic == "/odom":
            pairs = [
                (vec(x.twist.twist.linear), vec(y.twist.twist.linear))
                for x, y in zip(a, b, strict=True)
            ]
            pairs += [
                (quat(x.pose.pose.orientation), quat(y.pose.pose.orientation))
                for x, y in zip(a, b, strict=True)
            ]
        else:
            pairs = [
                (quat(x.transforms[0].transform.rotation), quat(y.transforms[0].transform.rotation))
                for x, y in zip(a, b, strict=True)
            ]
        for u, v in pairs:
            np.testing.assert_allclose(u, v, rtol=4e-16, atol=4e-16)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_goal_and_world_changes(exact_run, tmp_path):
    snaps = snapshots_of(exact_run)[:60]
    kinds, data = exact_run.world
    changed = []
    for i, s in enumerate(snaps):
        if i >= 20:
            s = s._replace(goal=(1.0, 2.0, 3.0, 0.5))
        if i >= 40:
            s = s._replace(kinds=kinds[:2], data=data[:2])
        changed.append(s)
    path = tmp_path / "changes.mcap"
    with bag.BagWriter(path, every=4) as writer:
        for s in changed:
            writer.write(s)
    msgs = read_rosbags(path)
    goals = msgs["/goal"]
    assert [s for s, _ in goals] == [round(changed[0].t_s * 1e9), round(changed[20].t_s * 1e9)]
    assert vec(goals[1][1].pose.position).tolist() == [1, 2, 3]
    np.testing.assert_allclose(
        matrix_of(quat(goals[1][1].pose.orientation)), rotation_WB(0, 0, 0.5), atol=1e-15
    )
    worlds = msgs["/obstacles"]
    assert [s for s, _ in worlds] == [round(changed[0].t_s * 1e9), round(changed[40].t_s * 1e9)]
    assert [len(m.markers) for _, m in worlds] == [9, 3]  # DELETEALL + markers
    assert len(msgs["/odom"]) == 15 and msgs["/odom"][1][0] == round(changed[4].t_s * 1e9)


def test_ctrl_c_keeps_the_live_recording(exact_run, tmp_path):
    path = tmp_path / "stopped.mcap"
    with pytest.raises(KeyboardInterrupt), bag.BagWriter(path) as writer:
        for i, snap in enumerate(snapshots_of(exact_run)):
            if i == 25:
                raise KeyboardInterrupt
            writer.write(snap)
    assert {t.topic: t.messages for t in bag.bag_info(path).topics}["/odom"] == 25
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stopped.mcap"]


def test_ctrl_c_leaves_no_bag_from_write_bag(exact_run, tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(bag._Store, "_ticks", interrupted)
    (tmp_path / "old.mcap").write_bytes(b"previous")
    for name, overwrite in (("new.mcap", False), ("old.mcap", True)):
        with pytest.raises(KeyboardInterrupt):
            bag.write_bag(exact_run, tmp_path / name, overwrite=overwrite)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.mcap"]
    assert (tmp_path / "old.mcap").read_bytes() == b"previous"


def test_a_failed_write_discards_the_recording(exact_run, tmp_path, monkeypatch):
    import errno

    snaps = snapshots_of(exact_run)
    path = tmp_path / "full.mcap"
    writer = bag.BagWriter(path)
    writer.write(snaps[0])

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(bag._Store, "write", full)
    with pytest.raises(bag.BagWriteError, match="No space left"):
        writer.write(snaps[1])
    with pytest.raises(bag.BagWriteError, match="failed earlier"):
        writer.write(snaps[2])
    assert writer.close() is None
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------
# refusals


def test_refusals(exact_run, tmp_path):
    existing = tmp_path / "there.mcap"
    existing.write_bytes(b"x")
    cases = {
        existing: "exists: pass overwrite=True",
        tmp_path: "not a regular file",
        tmp_path / "run.bag": "an MCAP file",
        tmp_path / "no" / "such.mcap": "no folder",
    }
    fifo = tmp_path / "fifo.mcap"
    os.mkfifo(fifo)
    cases[fifo] = "not a regular file"
    for path, problem in cases.items():
        for attempt in (
            lambda p=path: bag.BagWriter(p),
            lambda p=path: bag.write_bag(exact_run, p),
        ):
            with pytest.raises(InputError, match=problem) as err:
                attempt()
            assert "\n" not in err.value.message
    with pytest.raises(InputError, match="distro"):
        bag.BagWriter(tmp_path / "a.mcap", distro="noetic")
    for every in (0, -1, 1.5, True):
        with pytest.raises(InputError, match="every"):
            bag.write_bag(exact_run, tmp_path / "a.mcap", every=every)
    bag.write_bag(exact_run, existing, overwrite=True)
    assert bag.bag_info(existing).message_count > 0
    link = tmp_path / "link.mcap"
    link.symlink_to(existing)
    bag.write_bag(exact_run, link, overwrite=True, every=2)  # the file it names is written
    assert link.is_symlink() and bag.bag_info(existing).topics[2].messages == len(
        exact_run.rows[::2]
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo.mcap", "link.mcap", "there.mcap"]
    with pytest.raises(InputError) as err:
        bag.BagWriter(existing, where="record")
    assert err.value.message == f"record: '{existing}' exists: choose another name"


def test_a_killed_writer_leaves_a_folder_the_next_one_removes(exact_run, tmp_path):
    child = subprocess.Popen(["true"])  # a process that has ended
    child.wait()
    pid = child.pid
    left = tmp_path / f".run.mcap.{pid}-0badf00d.tmp"
    (left / "run").mkdir(parents=True)
    (left / "run" / "run.mcap").write_bytes(b"half a bag")
    mine = tmp_path / f".run.mcap.{os.getppid()}-0badf00d.tmp"  # a live process's: kept
    mine.mkdir()
    bag.write_bag(exact_run, tmp_path / "run.mcap")
    assert sorted(p.name for p in tmp_path.iterdir()) == [mine.name, "run.mcap"]
    with open(tmp_path / "run.mcap", "rb") as f:
        (metadata,) = list(make_reader(f).iter_metadata())
    assert "path: run.mcap" in metadata.metadata["serialized_metadata"]  # its own name


def test_bag_info_refusals(tmp_path, exact_run):
    good = bag.write_bag(exact_run, tmp_path / "good.mcap")
    whole = good.read_bytes()
    cases = {
        tmp_path / "none.mcap": "no such file",
        tmp_path: "is a folder",
        Path("/dev/null"): "not a regular file",
    }
    for name, content in (("junk.mcap", b"not a bag at all"), ("cut.mcap", whole[: len(whole) // 2]),
                          ("empty.mcap", b"")):  # fmt: skip
        (tmp_path / name).write_bytes(content)
        cases[tmp_path / name] = "not a readable MCAP bag"
    (tmp_path / "other.txt").write_bytes(whole)
    cases[tmp_path / "other.txt"] = "not an MCAP file"
    for path, problem in cases.items():
        with pytest.raises(InputError, match=problem) as err:
            bag.bag_info(path)
        assert "\n" not in err.value.message


# ---------------------------------------------------------------------------------------------
# the command line


def quadfield_cli(*args: str) -> subprocess.CompletedProcess:
    script = Path(sys.executable).with_name("quadfield")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "quadfield.cli"]
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run([*command, *args], capture_output=True, text=True, env=env, timeout=180)


def test_cli_run_bag_and_bag_info(tmp_path):
    out, target = tmp_path / "out", tmp_path / "flight.mcap"
    args = ["run", "report-sim1", "--set", "duration_s=2", "--no-figures", "--out", str(out)]
    done = quadfield_cli(*args, "--bag", str(target))
    assert done.returncode == 0, done.stderr
    assert f"wrote {target}" in done.stdout
    from quadfield.sim.result import read_csv

    csv = read_csv(out / "trajectory.csv")
    msgs = read_rosbags(target)
    position = np.array([vec(m.pose.pose.position) for _, m in msgs["/odom"]])
    np.testing.assert_allclose(position, np.stack([csv["x"], csv["y"], csv["z"]], 1), rtol=1e-9)
    info = quadfield_cli("bag-info", str(target))
    assert info.returncode == 0, info.stderr
    lines = info.stdout.splitlines()
    assert lines[0].startswith(f"{target}: {5 * 201 + 3} messages, 8 topics, 2.000 s")
    odom = next(line.split() for line in lines if line.startswith("/odom "))
    assert odom == ["/odom", "nav_msgs/msg/Odometry", "201", "0.000", "2.000", "2.000", "100"]
    other = ["--out", str(tmp_path / "other")]
    again = quadfield_cli(*args[:-2], *other, "--bag", str(target))
    assert again.returncode == 2 and again.stderr.count("\n") == 1
    assert again.stderr.startswith(f"error: --bag: '{target}' exists: give --force")
    assert not (tmp_path / "other").exists()  # refused before the flight
    replaced = quadfield_cli(*args, "--force", "--set", "duration_s=1", "--bag", str(target))
    assert replaced.returncode == 0, replaced.stderr
    assert {t.topic: t.messages for t in bag.bag_info(target).topics}["/odom"] == 101
    refused = quadfield_cli(*args, "--force", "--bag", str(tmp_path))
    assert refused.returncode == 2 and "not a regular file" in refused.stderr
    bad = quadfield_cli("bag-info", str(tmp_path / "missing.mcap"))
    assert bad.returncode == 2 and bad.stderr.strip() == (
        f"error: bag '{tmp_path / 'missing.mcap'}': no such file"
    )
