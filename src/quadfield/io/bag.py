"""ROS 2 bags of a flight (design §16.5): one MCAP file that Foxglove opens and
``ros2 bag play`` plays.

``BagWriter`` records a live run incrementally (one ``Snapshot`` per control tick);
``write_bag`` writes a finished ``Result``. Both write the same topics, with standard messages
(design §1 frames: the world frame is z up, the body frame x forward, z up):

=========================== ================================= ==============================
topic                       type                              written
=========================== ================================= ==============================
``/odom``                   ``nav_msgs/msg/Odometry``         every tick (``every``)
``/tf``                     ``tf2_msgs/msg/TFMessage``        every tick: world -> base_link
``/tf_static``              ``tf2_msgs/msg/TFMessage``        once: base_link -> laser
``/goal``                   ``geometry_msgs/msg/PoseStamped`` at the start and on a change
``/obstacles``              ``visualization_msgs/msg/         at the start and on a change
                            MarkerArray``
``/scan``                   ``sensor_msgs/msg/LaserScan``     each new scan of a ring
``/scan/points``            ``sensor_msgs/msg/PointCloud2``   each new scan of a block
``/quadfield/inputs``       ``std_msgs/msg/Float64MultiArray`` every tick: U1, U2, U3, U4 (N)
``/quadfield/rotor_forces`` ``std_msgs/msg/Float64MultiArray`` every tick: F1..F4 (N)
``/quadfield/clearance``    ``std_msgs/msg/Float64``          every tick: rho (m)
=========================== ================================= ==============================

Frames: ``world`` (fixed), ``base_link`` (the body, at the centre of mass) and ``laser``
(the scanner; identity to ``base_link``, since it sits at the centre of mass). ``/odom`` has
frame ``world`` and child ``base_link``: its pose is x, y, z and the quaternion of
R_WB = Rz(psi) Ry(theta) Rx(phi); its twist is in the child frame, as ROS expects: the linear
velocity R_WB^T v (m/s) and the body rates p, q, r (rad/s). Covariances are zero (unknown).
The two arrays carry one dimension labelled ``U1,U2,U3,U4`` (``F1,F2,F3,F4``) of size 4,
values in N. A scan's ranges are float32 (m), ``inf`` where a ray returned nothing; a block's
cloud is organised (height = vertical rays, width = horizontal rays, x, y, z float32 in the
laser frame), NaN where a ray returned nothing. Obstacles are markers in the ``world`` frame,
namespace ``obstacles``, id ``3 i + part``: a sphere a sphere, a cylinder a cylinder (an
infinite one ``DISPLAY_LENGTH_M`` long), a box a cube with its rotation, a half-space a flat
cube ``DISPLAY_LENGTH_M`` wide and ``HALFSPACE_THICKNESS_M`` thick lying on its plane, a
capsule a cylinder and two spheres; each array starts with a DELETEALL marker so that a viewer
forgets removed obstacles.

Stamps are simulated time: t = 0 s is the Unix epoch, so a message's stamp (and its log
time, in ns) is the simulated time itself, exact to the nanosecond. A live run paced at any
speed, and the same run flown offline, give the same stamps; ``ros2 bag play --clock`` plays
them as simulated time. (Viewers show dates in January 1970.)

Atomic: a bag is written into a hidden folder beside the target and its MCAP file renamed
into place when it is closed, so the target is never a partial file. A live recording
(``BagWriter``) keeps what was recorded whatever ends it (Ctrl-C, an error of the run): the
messages written so far are closed into a whole bag; only a failure of the writing itself (a
full disk) discards it. ``write_bag`` writes all or nothing: interrupted, it leaves no file.
An existing target is replaced only with ``overwrite``; a folder or special file never is.
"""

from __future__ import annotations

import contextlib
import math
import os
import secrets
import shutil
import struct
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from quadfield.errors import InputError
from quadfield.live.snapshot import ScanFrame, Snapshot
from quadfield.model.quaternions import (
    quaternion_from_matrix,
    quaternion_from_rpy,
    quaternion_z_to,
)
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

WORLD_FRAME = "world"
"""The fixed frame (z up, design §1)."""
BODY_FRAME = "base_link"
"""The body frame, at the centre of mass."""
LASER_FRAME = "laser"
"""The scanner's frame (identity to the body frame)."""
DISPLAY_LENGTH_M = 100.0
"""Length (m) an infinite cylinder is drawn with, and the width of a half-space's slab."""
HALFSPACE_THICKNESS_M = 0.05
"""Thickness (m) of the slab that draws a half-space (its top face on the plane)."""
DISTROS = ("jazzy", "humble")
"""The ROS 2 distributions whose message definitions (and type hashes) a bag can carry; the
messages quadfield writes have the same layout in both."""
TOPICS = {
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/goal": "geometry_msgs/msg/PoseStamped",
    "/obstacles": "visualization_msgs/msg/MarkerArray",
    "/scan": "sensor_msgs/msg/LaserScan",
    "/scan/points": "sensor_msgs/msg/PointCloud2",
    "/quadfield/inputs": "std_msgs/msg/Float64MultiArray",
    "/quadfield/rotor_forces": "std_msgs/msg/Float64MultiArray",
    "/quadfield/clearance": "std_msgs/msg/Float64",
}
"""Every topic a bag may hold and its message type (``/scan`` or ``/scan/points`` only with
laser sensing)."""
INPUT_LABEL = "U1,U2,U3,U4"
"""Label of the one dimension of ``/quadfield/inputs`` (4 values, N)."""
FORCE_LABEL = "F1,F2,F3,F4"
"""Label of the one dimension of ``/quadfield/rotor_forces`` (4 values, N)."""
_NS_PER_S = 1_000_000_000
_MAX_STAMP_S = 2.0**31 - 1.0  # builtin_interfaces/Time's seconds are int32

# visualization_msgs/msg/Marker constants
_CUBE, _SPHERE, _CYLINDER = 1, 2, 3
_ADD, _DELETEALL = 0, 3
_OBSTACLE_RGBA = (0.55, 0.57, 0.62, 0.7)
_HALFSPACE_RGBA = (0.45, 0.47, 0.5, 0.35)


# ---------------------------------------------------------------------------------------------
# geometry


def body_velocity(rpy: Any, v_W: Any) -> np.ndarray:
    """(..., 3) velocity in the body frame, R_WB^T v (m/s), of world velocities (..., 3) at
    attitudes (..., 3) roll, pitch, yaw (rad)."""
    rpy = np.asarray(rpy, dtype=float)
    v = np.asarray(v_W, dtype=float)
    cf, sf = np.cos(rpy[..., 0]), np.sin(rpy[..., 0])
    ct, st = np.cos(rpy[..., 1]), np.sin(rpy[..., 1])
    cp, sp = np.cos(rpy[..., 2]), np.sin(rpy[..., 2])
    # rows of R_WB^T are the columns of R_WB = Rz Ry Rx
    r00, r10, r20 = cp * ct, sp * ct, -st
    r01, r11, r21 = cp * st * sf - sp * cf, sp * st * sf + cp * cf, ct * sf
    r02, r12, r22 = cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        [
            r00 * vx + r10 * vy + r20 * vz,
            r01 * vx + r11 * vy + r21 * vz,
            r02 * vx + r12 * vy + r22 * vz,
        ],
        axis=-1,
    )


def stamp_ns(t_s: Any) -> np.ndarray:
    """Simulated times (s) as bag stamps (int64 ns since the epoch, which is t = 0)."""
    return np.rint(np.asarray(t_s, dtype=float) * _NS_PER_S).astype(np.int64)


# ---------------------------------------------------------------------------------------------
# CDR encoding (little endian, the ROS 2 wire format) of the few messages a bag holds


class _Cdr:
    """A CDR buffer: the 4-byte encapsulation header, then fields aligned to their size
    (offsets counted after the header). ``marks`` records where named numeric fields start."""

    __slots__ = ("buf", "marks")

    def __init__(self) -> None:
        self.buf = bytearray(b"\x00\x01\x00\x00")
        self.marks: dict[str, int] = {}

    def align(self, n: int) -> None:
        self.buf += b"\x00" * ((-(len(self.buf) - 4)) % n)

    def mark(self, name: str, size: int) -> None:
        self.align(size)
        self.marks[name] = len(self.buf)

    def u8(self, v: int) -> None:
        self.buf.append(v & 0xFF)

    def i32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<i", v)

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<I", v)

    def f32s(self, values: Sequence[float]) -> None:
        self.align(4)
        self.buf += struct.pack(f"<{len(values)}f", *values)

    def f64s(self, values: Any, name: str | None = None) -> None:
        if name is not None:
            self.mark(name, 8)
        self.align(8)
        self.buf += np.ascontiguousarray(values, dtype="<f8").tobytes()

    def string(self, text: str) -> None:
        data = text.encode()
        self.u32(len(data) + 1)
        self.buf += data + b"\x00"

    def header(self, ns: int, frame: str) -> None:
        self.mark("stamp", 4)
        self.i32(int(ns // _NS_PER_S))
        self.u32(int(ns % _NS_PER_S))
        self.string(frame)

    def seq_f32(self, values: np.ndarray) -> None:
        self.u32(len(values))
        self.align(4)
        self.buf += np.ascontiguousarray(values, dtype="<f4").tobytes()

    def seq_f64(self, values: Any, name: str | None = None) -> None:
        self.u32(len(values))
        self.f64s(values, name)

    def seq_u8(self, data: bytes) -> None:
        self.u32(len(data))
        self.buf += data

    def bytes(self) -> bytes:
        return bytes(self.buf)


def encode_odometry(ns: int, pose: Any, twist: Any) -> _Cdr:
    """nav_msgs/msg/Odometry: ``pose`` (7,) x, y, z (m), qx, qy, qz, qw; ``twist`` (6,) linear
    (m/s) and angular (rad/s) velocity in the child frame; stamp ``ns``."""
    c = _Cdr()
    c.header(ns, WORLD_FRAME)
    c.string(BODY_FRAME)
    c.f64s(pose, "pose")
    c.f64s(np.zeros(36))
    c.f64s(twist, "twist")
    c.f64s(np.zeros(36))
    return c


def encode_tf(ns: int, transforms: Sequence[tuple[str, str, Any]]) -> _Cdr:
    """tf2_msgs/msg/TFMessage of ``(parent, child, (7,) x, y, z (m), qx, qy, qz, qw)``."""
    c = _Cdr()
    c.u32(len(transforms))
    for i, (parent, child, values) in enumerate(transforms):
        c.header(ns, parent)
        c.string(child)
        c.f64s(values, f"transform{i}")
    return c


def encode_pose_stamped(ns: int, frame: str, pose: Any) -> _Cdr:
    """geometry_msgs/msg/PoseStamped: ``pose`` (7,) x, y, z (m), qx, qy, qz, qw."""
    c = _Cdr()
    c.header(ns, frame)
    c.f64s(pose, "pose")
    return c


def encode_float64(value: float) -> _Cdr:
    """std_msgs/msg/Float64."""
    c = _Cdr()
    c.f64s([value], "data")
    return c


def encode_float64_array(label: str, values: Any) -> _Cdr:
    """std_msgs/msg/Float64MultiArray: one dimension named ``label`` holding ``values``."""
    c = _Cdr()
    c.u32(1)
    c.string(label)
    c.u32(len(values))
    c.u32(len(values))
    c.u32(0)
    c.seq_f64(values, "data")
    return c


def encode_laser_scan(ns: int, scan: ScanFrame, geometry: tuple[float, ...]) -> _Cdr:
    """sensor_msgs/msg/LaserScan of a ring: ``geometry`` angle_min, angle_max,
    angle_increment (rad), time_increment, scan_time (s), range_min, range_max (m)."""
    c = _Cdr()
    c.header(ns, LASER_FRAME)
    c.f32s(geometry)
    c.seq_f32(np.asarray(scan.ranges_m, dtype=float))
    c.seq_f32(np.zeros(0))
    return c


_POINT_FIELDS = (("x", 0), ("y", 4), ("z", 8))
_FLOAT32 = 7  # sensor_msgs/msg/PointField.FLOAT32


def encode_point_cloud(ns: int, scan: ScanFrame) -> _Cdr:
    """sensor_msgs/msg/PointCloud2 of a block: organised, vertical rays x horizontal rays,
    points x, y, z float32 (m) in the laser frame, NaN where a ray returned nothing."""
    ranges = np.asarray(scan.ranges_m, dtype=float)
    with np.errstate(invalid="ignore"):
        points = np.asarray(scan.dirs_B, dtype=float) * ranges[:, None]
    points[~np.isfinite(ranges)] = np.nan
    data = np.ascontiguousarray(points, dtype="<f4").tobytes()
    c = _Cdr()
    c.header(ns, LASER_FRAME)
    c.u32(int(scan.vertical_rays))
    c.u32(int(scan.horizontal_rays))
    c.u32(len(_POINT_FIELDS))
    for name, offset in _POINT_FIELDS:
        c.string(name)
        c.u32(offset)
        c.u8(_FLOAT32)
        c.u32(1)
    c.u8(0)  # little endian
    c.u32(12)
    c.u32(12 * int(scan.horizontal_rays))
    c.seq_u8(data)
    c.u8(0)  # not dense: NaN points
    return c


class Marker(NamedTuple):
    """One obstacle marker (SI units): what ``/obstacles`` draws."""

    id: int
    """Marker id: 3 * obstacle index + part (part 1, 2: a capsule's end spheres)."""
    type: int
    """visualization_msgs/msg/Marker type: 1 cube, 2 sphere, 3 cylinder."""
    pose: tuple[float, ...]
    """x, y, z (m) of the centre, qx, qy, qz, qw of the orientation (the shape's z axis is a
    cylinder's axis, a slab's normal)."""
    scale: tuple[float, float, float]
    """Full size along the marker's x, y, z (m): diameters and lengths, not radii."""
    rgba: tuple[float, float, float, float]
    """Colour."""


def obstacle_markers(kinds: np.ndarray, data: np.ndarray) -> list[Marker]:
    """The markers of a world (``world.shapes`` rows, m), in obstacle order (see the module
    text for how each kind is drawn)."""
    markers: list[Marker] = []
    identity = (0.0, 0.0, 0.0, 1.0)
    for i, (kind, row) in enumerate(zip(np.asarray(kinds), np.asarray(data), strict=True)):
        k = int(kind)
        if k == SPHERE:
            c, d = row[SPHERE_CENTER : SPHERE_CENTER + 3], 2 * row[SPHERE_RADIUS]
            markers.append(Marker(3 * i, _SPHERE, (*c, *identity), (d, d, d), _OBSTACLE_RGBA))
        elif k == CYLINDER:
            c = row[CYLINDER_CENTER : CYLINDER_CENTER + 3]
            axis = row[CYLINDER_AXIS : CYLINDER_AXIS + 3]
            d, half = 2 * row[CYLINDER_RADIUS], row[CYLINDER_HALF_LENGTH]
            length = DISPLAY_LENGTH_M if not math.isfinite(half) else 2 * half
            q = quaternion_z_to(axis)
            markers.append(Marker(3 * i, _CYLINDER, (*c, *q), (d, d, length), _OBSTACLE_RGBA))
        elif k == BOX:
            c, half = row[BOX_CENTER : BOX_CENTER + 3], row[BOX_HALF : BOX_HALF + 3]
            q = quaternion_from_matrix(row[BOX_ROTATION : BOX_ROTATION + 9])
            size = (2 * half[0], 2 * half[1], 2 * half[2])
            markers.append(Marker(3 * i, _CUBE, (*c, *q), size, _OBSTACLE_RGBA))
        elif k == HALFSPACE:
            p, n = (
                row[HALFSPACE_POINT : HALFSPACE_POINT + 3],
                row[HALFSPACE_NORMAL : HALFSPACE_NORMAL + 3],
            )
            n = n / np.linalg.norm(n)
            c = p - n * (HALFSPACE_THICKNESS_M / 2)
            size = (DISPLAY_LENGTH_M, DISPLAY_LENGTH_M, HALFSPACE_THICKNESS_M)
            q = quaternion_z_to(n)
            markers.append(Marker(3 * i, _CUBE, (*c, *q), size, _HALFSPACE_RGBA))
        elif k == CAPSULE:
            a, b = row[CAPSULE_A : CAPSULE_A + 3], row[CAPSULE_B : CAPSULE_B + 3]
            d = 2 * row[CAPSULE_RADIUS]
            length = float(np.linalg.norm(b - a))
            if length > 0:
                q = quaternion_z_to(b - a)
                mid = (a + b) / 2
                markers.append(Marker(3 * i, _CYLINDER, (*mid, *q), (d, d, length), _OBSTACLE_RGBA))
            for part, end in ((1, a), (2, b)):
                markers.append(
                    Marker(3 * i + part, _SPHERE, (*end, *identity), (d, d, d), _OBSTACLE_RGBA)
                )
        else:
            raise InputError("bag", "obstacles", f"unknown obstacle kind {k}")
    return markers


def encode_marker_array(ns: int, markers: Sequence[Marker]) -> _Cdr:
    """visualization_msgs/msg/MarkerArray: a DELETEALL marker, then ``markers`` (ADD), in
    the ``world`` frame, namespace ``obstacles`` (the Marker of Humble and Jazzy alike)."""
    c = _Cdr()
    c.u32(len(markers) + 1)
    clear = Marker(0, _CUBE, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), (1.0, 1.0, 1.0), (0, 0, 0, 0))
    for marker, action in [(clear, _DELETEALL), *((m, _ADD) for m in markers)]:
        c.header(ns, WORLD_FRAME)
        c.string("obstacles")
        c.i32(marker.id)
        c.i32(marker.type)
        c.i32(action)
        c.f64s(marker.pose)
        c.f64s(marker.scale)
        c.f32s(marker.rgba)
        c.i32(0)  # lifetime: forever
        c.u32(0)
        c.u8(0)  # frame_locked
        c.u32(0)  # points
        c.u32(0)  # colors
        c.string("")  # texture_resource
        c.header(0, "")  # texture: sensor_msgs/CompressedImage
        c.string("")
        c.u32(0)
        c.u32(0)  # uv_coordinates
        c.string("")  # text
        c.string("")  # mesh_resource
        c.string("")  # mesh_file
        c.u32(0)
        c.u8(0)  # mesh_use_embedded_materials
    return c


class _Fixed:
    """A message whose layout never changes (only numbers do): encoded once, then filled for
    many ticks at once, straight into a (n, size) byte array."""

    def __init__(self, template: _Cdr, fields: dict[str, int]) -> None:
        self.template = np.frombuffer(template.bytes(), dtype=np.uint8)
        self.fields = {name: (template.marks[name], n) for name, n in fields.items()}
        self.stamp = template.marks.get("stamp")
        self.size = self.template.size

    def fill(self, columns: dict[str, np.ndarray], ns: np.ndarray | None = None) -> np.ndarray:
        """(n, size) messages: ``columns[name]`` (n, k) float64 per field, ``ns`` (n,) int64
        the header stamps (ns; for a message with a header)."""
        n = len(next(iter(columns.values())))
        out = np.tile(self.template, (n, 1))
        for name, (offset, k) in self.fields.items():
            values = np.ascontiguousarray(np.asarray(columns[name], dtype="<f8").reshape(n, k))
            out[:, offset : offset + 8 * k] = values.view(np.uint8).reshape(n, 8 * k)
        if self.stamp is not None and ns is not None:
            stamp = np.empty((n, 2), dtype="<u4")
            stamp[:, 0] = (ns // _NS_PER_S).astype("<i4").view("<u4")
            stamp[:, 1] = ns % _NS_PER_S
            out[:, self.stamp : self.stamp + 8] = stamp.view(np.uint8).reshape(n, 8)
        return out


def _fixed_messages() -> dict[str, _Fixed]:
    """The per-tick messages' layouts."""
    zero7 = np.zeros(7)
    return {
        "/odom": _Fixed(encode_odometry(0, zero7, np.zeros(6)), {"pose": 7, "twist": 6}),
        "/tf": _Fixed(encode_tf(0, [(WORLD_FRAME, BODY_FRAME, zero7)]), {"transform0": 7}),
        "/quadfield/inputs": _Fixed(encode_float64_array(INPUT_LABEL, np.zeros(4)), {"data": 4}),
        "/quadfield/rotor_forces": _Fixed(
            encode_float64_array(FORCE_LABEL, np.zeros(4)), {"data": 4}
        ),
        "/quadfield/clearance": _Fixed(encode_float64(0.0), {"data": 1}),
    }


def tick_messages(
    t_s: np.ndarray,
    states: np.ndarray,
    inputs: np.ndarray,
    forces: np.ndarray,
    rho: np.ndarray,
    layouts: dict[str, _Fixed] | None = None,
) -> dict[str, np.ndarray]:
    """The per-tick messages of n ticks: topic -> (n, size) encoded messages, from the times
    (n,) (s), states (n, >= 12) (``model.state`` layout: x, y, z (m), phi, theta, psi (rad),
    vx, vy, vz (m/s, world), p, q, r (rad/s, body)), inputs (n, 4) and rotor forces (n, 4)
    (N) and clearances (n,) (m)."""
    layouts = layouts or _fixed_messages()
    ns = stamp_ns(t_s)
    states = np.asarray(states, dtype=float)
    rpy = states[:, 3:6]
    q = quaternion_from_rpy(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    pose = np.concatenate([states[:, 0:3], q], axis=1)
    twist = np.concatenate([body_velocity(rpy, states[:, 6:9]), states[:, 9:12]], axis=1)
    return {
        "/odom": layouts["/odom"].fill({"pose": pose, "twist": twist}, ns),
        "/tf": layouts["/tf"].fill({"transform0": pose}, ns),
        "/quadfield/inputs": layouts["/quadfield/inputs"].fill({"data": inputs}),
        "/quadfield/rotor_forces": layouts["/quadfield/rotor_forces"].fill({"data": forces}),
        "/quadfield/clearance": layouts["/quadfield/clearance"].fill(
            {"data": np.asarray(rho, dtype=float).reshape(-1, 1)}
        ),
    }


def ring_geometry(scan: ScanFrame, rate_hz: float | None = None) -> tuple[float, ...]:
    """The LaserScan geometry of a ring (``sensors.laser.ray_directions_B``'s azimuths):
    angle_min, angle_max, angle_increment (rad), time_increment (0 s: all rays at once),
    scan_time (1 / rate, s; 0 when unknown), range_min, range_max (m)."""
    n, fov = int(scan.horizontal_rays), float(scan.horizontal_fov_rad)
    if math.isclose(fov, 2 * math.pi):
        start, step = -math.pi, 2 * math.pi / n
    elif n == 1:
        start, step = 0.0, 0.0
    else:
        start, step = -fov / 2, fov / (n - 1)
    scan_time = 1.0 / rate_hz if rate_hz else 0.0
    return (
        start,
        start + step * (n - 1),
        step,
        0.0,
        scan_time,
        float(scan.min_range_m),
        float(scan.max_range_m),
    )


def goal_pose(goal: Sequence[float]) -> np.ndarray:
    """(7,) x, y, z (m), qx, qy, qz, qw of a goal (x, y, z (m), psi (rad))."""
    x, y, z, psi = (float(v) for v in goal)
    return np.array([x, y, z, *quaternion_from_rpy(0.0, 0.0, psi)])


# ---------------------------------------------------------------------------------------------
# the file


def check_target(path: str | os.PathLike[str], overwrite: bool, where: str = "bag") -> Path:
    """The bag file ``path`` may name: an absent path, or a regular file with ``overwrite``
    (a symbolic link names its target); else one ``InputError`` naming ``where``."""
    from quadfield.io.outputs import is_regular_target

    if not isinstance(path, str | os.PathLike):
        raise InputError(where, None, f"expected a file path, got {type(path).__name__}")
    given = Path(path)
    target = Path(os.path.realpath(given)) if given.is_symlink() else given
    if not is_regular_target(target):
        raise InputError(
            where, None, f"'{given}' is not a regular file (a folder, a device or a FIFO)"
        )
    if os.path.lexists(target) and not overwrite:
        hint = {"bag": "pass overwrite=True to replace it"}.get(where, "choose another name")
        if where.startswith("-"):
            hint = "give --force to replace it"
        raise InputError(where, None, f"'{given}' exists: {hint}")
    if target.suffix != ".mcap":
        raise InputError(where, None, f"'{given}': a bag is an MCAP file, name it FILE.mcap")
    if not target.parent.is_dir():
        raise InputError(where, None, f"'{given}': no folder '{target.parent}'")
    return target


FAST_RECORDS = True
"""Write the per-tick messages as whole MCAP records, a chunk at a time (False: through
rosbags' ``Writer.write``, message by message; the bags are the same, about 8 times slower)."""
_CHUNK_BYTES = 2**20  # rosbags' MCAP storage closes a chunk past this size


def _fast_storage(writer: Any) -> bool:
    """Whether ``writer`` (a rosbags ``Writer``) stores into the uncompressed MCAP storage
    whose open chunk the fast path knows how to extend."""
    from rosbags.rosbag2.enums import CompressionMode
    from rosbags.rosbag2.storage_mcap import McapWriter

    storage = writer.storage
    chunk = getattr(storage, "chunk", None)
    return (
        type(storage) is McapWriter
        and writer.compression_mode == CompressionMode.NONE
        and all(hasattr(chunk, a) for a in ("bio", "msgs", "message_start_time"))
        and hasattr(storage, "channel_stats")
    )


def message_definitions(distro: str) -> dict[str, tuple[str, str]]:
    """Message type -> (definition text, RIHS01 hash) of every type in ``TOPICS``, for
    ``distro``: from rosbags' typestore, kept in the cache folder
    (``~/.cache/quadfield/bags``) by rosbags version, since building the typestore takes
    longer than writing most bags. A missing or unreadable cache is rebuilt."""
    import json
    from importlib.metadata import version

    from quadfield._jit_cache import cache_base

    path = cache_base() / "bags" / f"types-rosbags-{version('rosbags')}-{distro}.json"
    wanted = sorted(set(TOPICS.values()))
    with contextlib.suppress(OSError, ValueError, TypeError):
        cached = json.loads(path.read_text())
        if sorted(cached) == wanted and all(
            isinstance(v, list) and len(v) == 2 and all(isinstance(x, str) for x in v)
            for v in cached.values()
        ):
            return {k: (v[0], v[1]) for k, v in cached.items()}
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY if distro == "jazzy" else Stores.ROS2_HUMBLE)
    found = {t: (store.generate_msgdef(t, ros_version=2)[0], store.hash_rihs01(t)) for t in wanted}
    with contextlib.suppress(OSError):
        from quadfield.sim.result import atomic_write

        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda f: json.dump(found, f), binary=False)
    return found


def _remove_stale(target: Path) -> None:
    """Remove the hidden folders that writers of ``target`` killed mid-bag left beside it
    (``.NAME.PID-TOKEN.tmp``, PID no longer running)."""
    prefix = f".{target.name}."
    with contextlib.suppress(OSError), os.scandir(target.parent) as entries:
        for entry in entries:
            name = entry.name
            if not (name.startswith(prefix) and name.endswith(".tmp") and entry.is_dir()):
                continue
            pid = name[len(prefix) :].split("-", 1)[0]
            if not pid.isdigit() or int(pid) == os.getpid() or _alive(int(pid)):
                continue
            shutil.rmtree(entry.path, ignore_errors=True)


def _alive(pid: int) -> bool:
    """Whether a process ``pid`` runs (or cannot be told apart from one that does)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


class _Store:
    """The rosbags writer of one bag in a hidden folder beside its target."""

    def __init__(self, target: Path, distro: str) -> None:
        from rosbags.interfaces import (
            Qos,
            QosDurability,
            QosHistory,
            QosLiveliness,
            QosReliability,
            QosTime,
        )
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.target = target
        _remove_stale(target)
        self.folder = target.parent / f".{target.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp"
        self.folder.mkdir()
        # rosbags writes FOLDER/NAME/NAME.mcap: the file's own metadata then names the target
        self.bag = self.folder / target.stem
        try:
            self.definitions = message_definitions(distro)
            self.writer = Writer(self.bag, version=9, storage_plugin=StoragePlugin.MCAP)
            self.writer.open()
        except BaseException:
            shutil.rmtree(self.folder, ignore_errors=True)
            raise
        self.connections: dict[str, Any] = {}
        zero = QosTime(0, 0)
        self.latched = [
            Qos(
                QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
                zero, zero, QosLiveliness.AUTOMATIC, zero, False,
            )
        ]  # fmt: skip
        self.counts: dict[str, int] = {}

    def connection(self, topic: str) -> Any:
        conn = self.connections.get(topic)
        if conn is None:
            latched = topic in ("/tf_static", "/obstacles", "/goal")
            msgdef, digest = self.definitions[TOPICS[topic]]
            conn = self.writer.add_connection(
                topic,
                TOPICS[topic],
                msgdef=msgdef,
                rihs01=digest,
                offered_qos_profiles=self.latched if latched else (),
            )
            self.connections[topic] = conn
        return conn

    def write(self, topic: str, ns: int, data: Any) -> None:
        self.writer.write(self.connection(topic), int(ns), data)

    def write_ticks(
        self, ns: np.ndarray, messages: dict[str, np.ndarray], extra_ns: list[int], extra: Any
    ) -> None:
        """Write the per-tick ``messages`` (topic -> (n, size) encoded) at stamps ``ns``
        (n,) int64, in time order, calling ``extra(k)`` before the first tick later than
        ``extra_ns[k]`` (a scan between two ticks)."""
        conns = [self.connection(topic) for topic in messages]
        blocks = [np.ascontiguousarray(block) for block in messages.values()]
        n = len(ns)
        # tick i's messages are written in one piece; the scans, where they fall between
        bounds = np.searchsorted(ns, np.asarray(extra_ns, dtype=np.int64), side="left")
        start = 0
        for k, stop in enumerate([*bounds.tolist(), n]):
            if stop > start:
                self._ticks(conns, blocks, ns, start, stop)
                start = stop
            if k < len(extra_ns):
                extra(k)

    def _ticks(self, conns: list, blocks: list, ns: np.ndarray, start: int, stop: int) -> None:
        """Ticks ``start`` .. ``stop`` - 1: through the fast path where the storage is the
        one it knows, else message by message."""
        if FAST_RECORDS and _fast_storage(self.writer):
            self._records(conns, blocks, ns, start, stop)
            return
        write = self.writer.write
        views = [(memoryview(b).cast("B"), b.shape[1]) for b in blocks]
        for i in range(start, stop):
            stamp = int(ns[i])
            for conn, (flat, size) in zip(conns, views, strict=True):
                write(conn, stamp, flat[i * size : (i + 1) * size])

    def _records(self, conns: list, blocks: list, ns: np.ndarray, start: int, stop: int) -> None:
        """Append ticks ``start`` .. ``stop`` - 1 as whole MCAP message records to the
        writer's open chunk, exactly as its ``write`` would, one piece per chunk (rosbags'
        MCAP storage: ``McapWriter.write``; chunks are closed past 1 MiB, as it does)."""
        writer = self.writer
        storage: Any = writer.storage
        fields: list[tuple[str, Any]] = []
        for j, block in enumerate(blocks):
            fields += [
                (f"op{j}", "u1"), (f"len{j}", "<u8"), (f"cid{j}", "<u2"), (f"seq{j}", "<u4"),
                (f"log{j}", "<u8"), (f"pub{j}", "<u8"), (f"data{j}", ("u1", block.shape[1])),
            ]  # fmt: skip
        dtype = np.dtype(fields)
        layout: Any = dtype.fields
        starts = [int(layout[f"op{j}"][1]) for j in range(len(blocks))]
        i = start
        while i < stop:
            chunk = storage.chunk
            room = _CHUNK_BYTES - chunk.bio.tell()
            count = min(stop - i, max(1, room // dtype.itemsize + 1))
            rec = np.zeros(count, dtype=dtype)
            stamps = ns[i : i + count].astype("<u8")
            for j, (conn, block) in enumerate(zip(conns, blocks, strict=True)):
                rec[f"op{j}"] = 0x05
                rec[f"len{j}"] = 2 + 4 + 8 + 8 + block.shape[1]
                rec[f"cid{j}"] = conn.id
                rec[f"log{j}"] = stamps
                rec[f"pub{j}"] = stamps
                rec[f"data{j}"] = block[i : i + count]
            base = chunk.bio.tell()
            chunk.bio.write(rec.tobytes())
            first, last = int(ns[i]), int(ns[i + count - 1])
            stamp_list = ns[i : i + count].tolist()
            row_starts = base + dtype.itemsize * np.arange(count, dtype=np.int64)
            for j, conn in enumerate(conns):
                offsets = (row_starts + starts[j]).tolist()
                chunk.msgs[conn.id].extend(zip(stamp_list, offsets, strict=True))
                storage.channel_stats[conn.id] += count
                writer.counts[conn.id] += count
            chunk.message_start_time = min(first, chunk.message_start_time)
            chunk.message_end_time = max(last, chunk.message_end_time)
            storage.message_start_time = min(first, storage.message_start_time)
            storage.message_end_time = max(last, storage.message_end_time)
            writer.min_timestamp = min(first, writer.min_timestamp)
            writer.max_timestamp = max(last, writer.max_timestamp)
            if chunk.bio.tell() > _CHUNK_BYTES:
                storage.close_chunk()
            i += count

    def close(self, overwrite: bool) -> None:
        self.writer.close()
        written = self.bag / f"{self.bag.name}.mcap"
        try:
            if overwrite:
                os.replace(written, self.target)
            else:
                os.link(written, self.target)  # fails, never replaces, when a file appeared
        except FileExistsError:
            raise InputError(
                "bag", None, f"'{self.target}' appeared while recording: give --force"
            ) from None
        finally:
            self.discard()

    def discard(self) -> None:
        with contextlib.suppress(Exception):
            self.writer.abort()
        shutil.rmtree(self.folder, ignore_errors=True)


class BagWriter:
    """A ROS 2 bag (MCAP) recorded one ``Snapshot`` at a time; a context manager.

    ``path`` the target FILE.mcap; ``overwrite`` replace an existing file; ``every`` write the
    per-tick topics (``/odom``, ``/tf``, the inputs, rotor forces and clearance) for every
    ``every``-th snapshot (the goal, the obstacles and new scans are written whenever they
    change, whatever ``every``); ``distro`` the message definitions ("jazzy" or "humble");
    ``scan_rate_hz`` the scanner's rate (the LaserScan's ``scan_time``; optional). The target
    is checked at once (``InputError``); the bag appears there on ``close()`` (see the module
    text for what Ctrl-C and errors leave)."""

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        overwrite: bool = False,
        every: int = 1,
        distro: str = "jazzy",
        scan_rate_hz: float | None = None,
        where: str = "bag",
    ) -> None:
        """Check the target and the options (``InputError`` naming ``where``, the command or
        option that gave the path); nothing is written yet."""
        if distro not in DISTROS:
            raise InputError("bag", "distro", f"'{distro}' is none of {', '.join(DISTROS)}")
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise InputError("bag", "every", f"must be a whole number >= 1, got {every!r}")
        self.target = check_target(path, overwrite, where)
        self.path = self.target
        """Where the bag appears (the target, a symbolic link resolved)."""
        self.overwrite = overwrite
        self.every = every
        self.distro = distro
        self.scan_rate_hz = scan_rate_hz
        self.count = 0
        """Snapshots seen."""
        self._store: _Store | None = None
        self._layouts = _fixed_messages()
        self._goal: tuple | None = None
        self._world: tuple[bytes, bytes] | None = None
        self._scan_t: float | None = None
        self.failed = False
        """Whether writing failed (the recording was discarded)."""

    def __enter__(self) -> BagWriter:
        """Open the bag (in its hidden folder)."""
        self.open()
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        """Close the bag into place, whatever ended the block, unless writing it failed."""
        if self._store is None:
            return
        if exc_type is not None and isinstance(exc, BagWriteError):
            self.abort()
            return
        self.close()

    def open(self) -> None:
        """Open the bag for writing (``__enter__`` does it)."""
        if self._store is None:
            self._store = self._guard(lambda: _Store(self.target, self.distro))

    @property
    def is_open(self) -> bool:
        """Whether the bag is open for writing."""
        return self._store is not None

    def _guard(self, action: Any) -> Any:
        try:
            return action()
        except OSError as exc:  # the recording is lost: nothing is left behind
            self.abort()
            self.failed = True
            raise BagWriteError(
                exc.errno or 0, f"cannot write the bag '{self.target}': {exc.strerror or exc}"
            ) from None

    def write(self, snap: Snapshot) -> None:
        """Record one snapshot (simulated time ``snap.t_s`` in s, non-decreasing)."""
        if self.failed:
            raise BagWriteError(0, f"the bag '{self.target}' failed earlier and was discarded")
        if self._store is None:
            self.open()
        store = self._store
        assert store is not None
        ns = int(stamp_ns(snap.t_s))
        if not 0 <= snap.t_s <= _MAX_STAMP_S:
            raise InputError("bag", "t_s", f"time {snap.t_s!r} s is outside 0 .. 2^31 s")
        first = self.count == 0
        self._guard(lambda: self._write(store, snap, ns, first))
        self.count += 1

    def _write(self, store: _Store, snap: Snapshot, ns: int, first: bool) -> None:
        if first:
            identity = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
            store.write(
                "/tf_static", ns, encode_tf(ns, [(BODY_FRAME, LASER_FRAME, identity)]).bytes()
            )
        goal = tuple(float(v) for v in snap.goal)
        if goal != self._goal:
            store.write("/goal", ns, encode_pose_stamped(ns, WORLD_FRAME, goal_pose(goal)).bytes())
            self._goal = goal
        world = (np.asarray(snap.kinds).tobytes(), np.asarray(snap.data).tobytes())
        if world != self._world:
            markers = obstacle_markers(snap.kinds, snap.data)
            store.write("/obstacles", ns, encode_marker_array(ns, markers).bytes())
            self._world = world
        scan = snap.scan
        if scan is not None and scan.t_s != self._scan_t:
            self._scan_t = scan.t_s
            write_scan(store, scan, self.scan_rate_hz)
        if self.count % self.every == 0:
            for topic, data in self._tick(snap, ns):
                store.write(topic, ns, data)

    def _tick(self, snap: Snapshot, ns: int) -> list[tuple[str, bytes]]:
        """One snapshot's per-tick messages (the bytes ``tick_messages`` gives, in scalar
        arithmetic: a live recording pays microseconds per tick, not numpy's overheads)."""
        x, y, z, phi, theta, psi, vx, vy, vz, p, q, r = (float(v) for v in snap.state[:12])
        hf, ht, hp = phi * 0.5, theta * 0.5, psi * 0.5
        cf, sf, ct, st = math.cos(hf), math.sin(hf), math.cos(ht), math.sin(ht)
        cp, sp = math.cos(hp), math.sin(hp)
        pose = (
            x, y, z,
            sf * ct * cp - cf * st * sp, cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp, cf * ct * cp + sf * st * sp,
        )  # fmt: skip
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        twist = (
            cp * ct * vx + sp * ct * vy - st * vz,
            (cp * st * sf - sp * cf) * vx + (sp * st * sf + cp * cf) * vy + ct * sf * vz,
            (cp * st * cf + sp * sf) * vx + (sp * st * cf - cp * sf) * vy + ct * cf * vz,
            p, q, r,
        )  # fmt: skip
        stamp = (int(ns // _NS_PER_S), int(ns % _NS_PER_S))
        values: dict[str, dict[str, tuple[float, ...]]] = {
            "/odom": {"pose": pose, "twist": twist},
            "/tf": {"transform0": pose},
            "/quadfield/inputs": {"data": tuple(float(v) for v in snap.inputs)},
            "/quadfield/rotor_forces": {"data": tuple(float(v) for v in snap.forces_N)},
            "/quadfield/clearance": {"data": (float(snap.rho_m),)},
        }
        out = []
        for topic, fields in values.items():
            layout = self._layouts[topic]
            buf = bytearray(layout.template)
            if layout.stamp is not None:
                struct.pack_into("<iI", buf, layout.stamp, *stamp)
            for name, numbers in fields.items():
                struct.pack_into(f"<{len(numbers)}d", buf, layout.fields[name][0], *numbers)
            out.append((topic, bytes(buf)))
        return out

    def close(self) -> Path | None:
        """Finish the bag and put it in place; returns its path (None if nothing was
        opened). Raises ``InputError`` when the target appeared meanwhile (no ``overwrite``)."""
        store, self._store = self._store, None
        if store is None:
            return None
        try:
            store.close(self.overwrite)
        except OSError as exc:
            store.discard()
            raise BagWriteError(
                exc.errno or 0, f"cannot write the bag '{self.target}': {exc.strerror or exc}"
            ) from None
        return self.target

    def abort(self) -> None:
        """Discard the bag: nothing appears at the target."""
        store, self._store = self._store, None
        if store is not None:
            store.discard()


class BagWriteError(OSError):
    """Writing a bag failed (a full disk, a lost folder); ``str()`` is one line."""

    def __str__(self) -> str:
        return str(self.strerror)


def write_scan(store: _Store, scan: ScanFrame, rate_hz: float | None) -> None:
    """Write one scan: a ring on ``/scan``, a block on ``/scan/points``, stamped at its time."""
    ns = int(stamp_ns(scan.t_s))
    if scan.pattern == "ring":
        store.write("/scan", ns, encode_laser_scan(ns, scan, ring_geometry(scan, rate_hz)).bytes())
    else:
        store.write("/scan/points", ns, encode_point_cloud(ns, scan).bytes())


# ---------------------------------------------------------------------------------------------
# a finished run


def result_scans(result: Any) -> Iterator[ScanFrame]:
    """The kept scans of a ``Result`` (its ``ScanLog`` and its scenario's ``[laser]``), as
    ``ScanFrame`` in time order; none with exact sensing."""
    log = result.scans
    if log is None or not len(log.t):
        return
    las = result.scenario.laser
    vertical = 1 if las.pattern == "ring" else int(las.vertical_rays)
    for i in range(len(log.t)):
        if not math.isfinite(float(log.t[i])):
            continue
        yield ScanFrame(
            t_s=float(log.t[i]),
            position_m=log.pose[i, :3],
            rpy_rad=log.pose[i, 3:6],
            ranges_m=log.ranges[i],
            dirs_B=log.dirs_B,
            pattern=las.pattern,
            horizontal_rays=int(las.horizontal_rays),
            vertical_rays=vertical,
            horizontal_fov_rad=float(las.horizontal_fov_rad),
            vertical_fov_rad=float(las.vertical_fov_rad),
            min_range_m=float(las.min_range_m),
            max_range_m=float(las.max_range_m),
        )


def write_bag(
    result: Any,
    path: str | os.PathLike[str],
    *,
    overwrite: bool = False,
    every: int = 1,
    distro: str = "jazzy",
    where: str = "bag",
) -> Path:
    """Write a finished run (``sim.result.Result``) as a ROS 2 bag (MCAP) at ``path``: the
    topics of ``BagWriter``, the per-tick ones for every ``every``-th output row, the goal and
    obstacles once at t = 0, its kept scans at their times. All or nothing: an interruption
    (Ctrl-C) or error leaves no file. Returns the path; ``InputError`` (naming ``where``,
    the option that gave the path) for a bad target."""
    from quadfield.sim.signals import COL_F, COL_RHO, COL_STATE, COL_T, COL_U2

    if distro not in DISTROS:
        raise InputError("bag", "distro", f"'{distro}' is none of {', '.join(DISTROS)}")
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise InputError("bag", "every", f"must be a whole number >= 1, got {every!r}")
    target = check_target(path, overwrite, where)
    rows = np.asarray(result.rows, dtype=float)[::every]
    if rows.shape[0] and not (rows[0, COL_T] >= 0 and rows[-1, COL_T] <= _MAX_STAMP_S):
        raise InputError("bag", "t", "times outside 0 .. 2^31 s")
    sc = result.scenario
    goal = (*map(float, sc.goal.position_m), float(sc.goal.yaw_rad))
    if result.world is not None:
        kinds, data = result.world
    else:
        from quadfield.scenario.checks import obstacle_arrays

        kinds, data = obstacle_arrays(sc)
    inputs = np.concatenate(
        [rows[:, COL_STATE + 12 : COL_STATE + 13], rows[:, COL_U2 : COL_U2 + 3]], axis=1
    )
    messages = tick_messages(
        rows[:, COL_T],
        rows[:, COL_STATE : COL_STATE + 12],
        inputs,
        rows[:, COL_F : COL_F + 4],
        rows[:, COL_RHO],
    )
    ns = stamp_ns(rows[:, COL_T])
    rate = float(sc.laser.rate_hz) if sc.sensing == "laser" else None
    store = _Store(target, distro)
    try:
        t0 = int(ns[0]) if len(ns) else 0
        identity = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        store.write("/tf_static", t0, encode_tf(t0, [(BODY_FRAME, LASER_FRAME, identity)]).bytes())
        store.write("/goal", t0, encode_pose_stamped(t0, WORLD_FRAME, goal_pose(goal)).bytes())
        markers = obstacle_markers(kinds, data)
        store.write("/obstacles", t0, encode_marker_array(t0, markers).bytes())
        scans = list(result_scans(result))
        scan_ns = [int(stamp_ns(scan.t_s)) for scan in scans]
        store.write_ticks(ns, messages, scan_ns, lambda k: write_scan(store, scans[k], rate))
        store.close(overwrite)
    except BaseException:
        store.discard()
        raise
    return target


# ---------------------------------------------------------------------------------------------
# reading


class TopicInfo(NamedTuple):
    """One topic of a bag: what ``bag-info`` prints."""

    topic: str
    type: str
    """Message type (``nav_msgs/msg/Odometry``)."""
    messages: int
    """Messages on the topic."""
    first_s: float
    """First message's log time (s; simulated time in quadfield's bags); NaN when none."""
    last_s: float
    """Last message's log time (s); NaN when none."""

    @property
    def frequency_hz(self) -> float:
        """Mean rate (Hz): (count - 1) over the time from first to last; NaN for fewer than
        two messages or none apart."""
        span = self.last_s - self.first_s
        return (self.messages - 1) / span if self.messages > 1 and span > 0 else math.nan


class BagInfo(NamedTuple):
    """A bag's summary: its topics in name order and its time span (s)."""

    path: Path
    topics: list[TopicInfo]
    start_s: float
    """Earliest log time (s); NaN for an empty bag."""
    end_s: float
    """Latest log time (s); NaN for an empty bag."""

    @property
    def message_count(self) -> int:
        """Messages in all."""
        return sum(t.messages for t in self.topics)

    @property
    def duration_s(self) -> float:
        """From the first message to the last (s); 0 for an empty bag."""
        return self.end_s - self.start_s if self.message_count else 0.0


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """Read a ROS 2 bag's MCAP file (any writer's) and summarise it: every topic's type,
    message count, first and last log time (every message is read, its data skipped). A path
    that is not a readable MCAP file is one ``InputError`` naming it."""
    import stat

    where = f"bag '{os.fspath(path)}'"
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise InputError(where, None, "no such file") from None
    except (OSError, ValueError) as exc:
        raise InputError(where, None, f"cannot read it: {getattr(exc, 'strerror', exc)}") from None
    if stat.S_ISDIR(mode):
        raise InputError(where, None, "is a folder: give the bag's .mcap file")
    if not stat.S_ISREG(mode):
        raise InputError(where, None, "is not a regular file (a device, a FIFO or a socket)")
    if Path(path).suffix != ".mcap":
        raise InputError(where, None, "is not an MCAP file (FILE.mcap)")
    from rosbags.rosbag2 import Reader

    first: dict[str, int] = {}
    last: dict[str, int] = {}
    counts: dict[str, int] = {}
    try:
        with Reader(Path(path)) as reader:
            types = {c.topic: c.msgtype for c in reader.connections}
            for conn, stamp, _ in reader.messages():
                topic = conn.topic
                counts[topic] = counts.get(topic, 0) + 1
                first[topic] = min(stamp, first.get(topic, stamp))
                last[topic] = max(stamp, last.get(topic, stamp))
    except Exception as exc:  # a corrupt file can fail anywhere in the reader
        text = str(exc) or type(exc).__name__
        raise InputError(where, None, f"not a readable MCAP bag: {text}") from None
    topics = [
        TopicInfo(
            topic,
            types[topic],
            counts.get(topic, 0),
            first[topic] / _NS_PER_S if topic in first else math.nan,
            last[topic] / _NS_PER_S if topic in last else math.nan,
        )
        for topic in sorted(types)
    ]
    start = min(first.values()) / _NS_PER_S if first else math.nan
    end = max(last.values()) / _NS_PER_S if last else math.nan
    return BagInfo(Path(path), topics, start, end)
