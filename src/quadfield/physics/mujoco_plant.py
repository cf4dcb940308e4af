"""MuJoCo as the plant: an independent physics engine steps the rigid body (design §5.3).

The scene is generated from the scenario: one free body with the vehicle's mass and principal
inertia, and every obstacle as a static geom of the world body, in the world's order (so a
geom id is an obstacle index): sphere, cylinder (an infinite one as one 4·10⁶ m long), box,
half-space (a plane) and capsule. Nothing collides (contacts are off): as on the other plants a
touch is recorded through the clearance ρ, not simulated.

The inputs reach the body through four actuators on a site at its centre of mass: the thrust
U1 along the body's z axis and the torques l U2, l U3 and κ U4 about the body axes, so MuJoCo
turns them with the body at every stage of its RK4. The drag and the rotors' gyroscopic terms
of eq. (4), where the vehicle has them, are an applied wrench (``xfrc_applied``) recomputed
from the state at every MuJoCo step (held within the step); gravity is MuJoCo's. MuJoCo integrates the Newton–Euler equations itself (its RK4 at the
scenario's ``dt_s``), so what it computes is independent of ``model.dynamics``.

The state is read back as the model's 12: position and world-frame velocity from the free
joint, roll-pitch-yaw from the quaternion (yaw kept continuous from the previous reading), body
rates from the joint's angular velocity (body frame).

The laser's rays are cast by MuJoCo (``mj_multiRay``, ``MujocoPlant.cast_rays``) against the
obstacle geoms, the vehicle's own body excluded, from the pose the controller reads at the tick;
the measurement (noise, dropouts, range limits), the estimate and the scan log are the compiled
ones of ``sensors.laser`` (``take_scan``), shared with the other plants.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from quadfield.model import state as S
from quadfield.model.frames import Trig
from quadfield.sensors.laser import world_directions
from quadfield.world.shapes import nearest

INFINITE_HALF_LENGTH_M = 2e6
"""Half length of the cylinder that stands for an infinite one (m): past the world's domain."""


def _numbers(values: Any) -> str:
    """Floats for MJCF, written so that they read back exactly."""
    return " ".join(repr(float(v)) for v in np.ravel(values))


def obstacle_geoms(kinds: np.ndarray, data: np.ndarray) -> list[str]:
    """MJCF ``<geom>`` elements of the world arrays ``kinds`` (n,), ``data`` (n, 16) (m),
    one per obstacle, in order (see ``world.shapes`` for the row layouts)."""
    from quadfield.world.shapes import BOX, CAPSULE, CYLINDER, HALFSPACE, SPHERE

    geoms = []
    for kind, row in zip(kinds, data, strict=True):
        c = row[0:3]
        if kind == SPHERE:
            geoms.append(f'<geom type="sphere" pos="{_numbers(c)}" size="{_numbers(row[3:4])}"/>')
        elif kind == CYLINDER:
            half = row[7] if math.isfinite(row[7]) else INFINITE_HALF_LENGTH_M
            geoms.append(
                f'<geom type="cylinder" pos="{_numbers(c)}" zaxis="{_numbers(row[3:6])}" '
                f'size="{_numbers([row[6], half])}"/>'
            )
        elif kind == BOX:
            R = row[6:15].reshape(3, 3)
            geoms.append(
                f'<geom type="box" pos="{_numbers(c)}" '
                f'xyaxes="{_numbers([*R[:, 0], *R[:, 1]])}" size="{_numbers(row[3:6])}"/>'
            )
        elif kind == HALFSPACE:
            geoms.append(
                f'<geom type="plane" pos="{_numbers(c)}" zaxis="{_numbers(row[3:6])}" '
                f'size="0 0 1"/>'
            )
        elif kind == CAPSULE and np.array_equal(row[0:3], row[3:6]):  # a capsule of no length
            geoms.append(f'<geom type="sphere" pos="{_numbers(c)}" size="{_numbers(row[6:7])}"/>')
        elif kind == CAPSULE:
            geoms.append(
                f'<geom type="capsule" fromto="{_numbers(row[0:6])}" size="{_numbers(row[6:7])}"/>'
            )
        else:
            raise ValueError(f"no MuJoCo geom for obstacle kind {kind}")
    return geoms


def scene_mjcf(vp: Any, kinds: np.ndarray, data: np.ndarray, dt_s: float, radius_m: float) -> str:
    """The MJCF text of a scene: the vehicle ``vp`` (VehicleParams, SI) as a free body
    ``vehicle`` (a sphere of ``radius_m`` (m) to be seen, not to collide), the obstacles
    (``obstacle_geoms``), MuJoCo's RK4 at ``dt_s`` (s), gravity ``vp.gravity_m_per_s2``."""
    inertia = _numbers([vp.inertia_x_kg_m2, vp.inertia_y_kg_m2, vp.inertia_z_kg_m2])
    return (
        '<mujoco model="quadfield">'
        f'<option timestep="{dt_s!r}" integrator="RK4" '
        f'gravity="0 0 {-float(vp.gravity_m_per_s2)!r}"><flag contact="disable"/></option>'
        "<worldbody>"
        + "".join(obstacle_geoms(kinds, data))
        + '<body name="vehicle" pos="0 0 0"><freejoint/>'
        f'<inertial pos="0 0 0" mass="{float(vp.mass_kg)!r}" diaginertia="{inertia}"/>'
        f'<geom type="sphere" size="{max(float(radius_m), 0.05)!r}" contype="0" '
        'conaffinity="0" mass="0" rgba="0.9 0.4 0.1 1"/>'
        '<site name="rotors" pos="0 0 0"/>'
        "</body></worldbody><actuator>"
        # body-frame thrust and torques: MuJoCo turns them with the body at every RK4 stage
        '<motor name="thrust" site="rotors" gear="0 0 1 0 0 0" ctrllimited="false"/>'
        '<motor name="roll" site="rotors" gear="0 0 0 1 0 0" ctrllimited="false"/>'
        '<motor name="pitch" site="rotors" gear="0 0 0 0 1 0" ctrllimited="false"/>'
        '<motor name="yaw" site="rotors" gear="0 0 0 0 0 1" ctrllimited="false"/>'
        "</actuator></mujoco>"
    )


# ---------------------------------------------------------------------------------------------
# attitude conversions (w, x, y, z quaternions, MuJoCo's order; R_WB = Rz(psi) Ry(theta) Rx(phi))


@njit(cache=True, error_model="numpy")
def quat_from_rpy(phi: float, theta: float, psi: float) -> tuple:
    """The unit quaternion (w, x, y, z) of roll ``phi``, pitch ``theta``, yaw ``psi`` (rad)."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@njit(cache=True, error_model="numpy")
def rpy_from_quat(w: float, x: float, y: float, z: float, psi_near: float) -> tuple:
    """Roll, pitch, yaw (rad) of the quaternion (w, x, y, z) (normalized here); the yaw is
    the one of its 2 pi family nearest ``psi_near`` (rad), so a yaw read at every step stays
    continuous."""
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    r10 = 2.0 * (x * y + w * z)
    r00 = 1.0 - 2.0 * (y * y + z * z)
    phi = math.atan2(r21, r22)
    theta = -math.asin(max(-1.0, min(1.0, r20)))
    psi = math.atan2(r10, r00)
    psi += 2.0 * math.pi * round((psi_near - psi) / (2.0 * math.pi))
    return phi, theta, psi


@njit(cache=True, error_model="numpy")
def read_state(qpos: np.ndarray, qvel: np.ndarray, psi_near: float, x: np.ndarray) -> None:
    """The model's 12 states into ``x`` from a free joint's ``qpos`` (7,) (m, quaternion) and
    ``qvel`` (6,) (world-frame m/s, body-frame rad/s); yaw continuous from ``psi_near``."""
    x[S.X], x[S.Y], x[S.Z] = qpos[0], qpos[1], qpos[2]
    phi, theta, psi = rpy_from_quat(qpos[3], qpos[4], qpos[5], qpos[6], psi_near)
    x[S.PHI], x[S.THETA], x[S.PSI] = phi, theta, psi
    x[S.VX], x[S.VY], x[S.VZ] = qvel[0], qvel[1], qvel[2]
    x[S.P], x[S.Q], x[S.R] = qvel[3], qvel[4], qvel[5]


@njit(cache=True, error_model="numpy")
def write_state(x: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
    """A free joint's ``qpos`` (7,) and ``qvel`` (6,) from the model's 12 states ``x``."""
    qpos[0], qpos[1], qpos[2] = x[S.X], x[S.Y], x[S.Z]
    w, qx, qy, qz = quat_from_rpy(x[S.PHI], x[S.THETA], x[S.PSI])
    qpos[3], qpos[4], qpos[5], qpos[6] = w, qx, qy, qz
    qvel[0], qvel[1], qvel[2] = x[S.VX], x[S.VY], x[S.VZ]
    qvel[3], qvel[4], qvel[5] = x[S.P], x[S.Q], x[S.R]


@njit(cache=True, error_model="numpy")
def apply_wrench(qpos: np.ndarray, qvel: np.ndarray, vp, out: np.ndarray) -> None:
    """The world-frame force (N) and torque (N m), ``out`` (6,), of the state-dependent terms
    of eq. (4) at the state ``qpos`` (7,), ``qvel`` (6,): the drag and the rotors' gyroscopic
    torque (the inputs are actuators)."""
    n = math.sqrt(qpos[3] ** 2 + qpos[4] ** 2 + qpos[5] ** 2 + qpos[6] ** 2)
    w, x, y, z = qpos[3] / n, qpos[4] / n, qpos[5] / n, qpos[6] / n
    R00, R01, R02 = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    R10, R11, R12 = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    R20, R21, R22 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    vx, vy, vz = qvel[0], qvel[1], qvel[2]
    p, q, r = qvel[3], qvel[4], qvel[5]
    half_rho = 0.5 * vp.air_density_kg_per_m3
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    out[0] = -half_rho * vp.drag_x * vx * speed
    out[1] = -half_rho * vp.drag_y * vy * speed
    out[2] = -half_rho * vp.drag_z * vz * speed
    rate = math.sqrt(p * p + q * q + r * r)
    Ir, Om = vp.rotor_inertia_kg_m2, vp.rotor_speed_sum_rad_s
    tx = -half_rho * vp.drag_p * p * rate + Ir * q * Om
    ty = -half_rho * vp.drag_q * q * rate - Ir * p * Om
    tz = -half_rho * vp.drag_r * r * rate
    out[3] = R00 * tx + R01 * ty + R02 * tz
    out[4] = R10 * tx + R11 * ty + R12 * tz
    out[5] = R20 * tx + R21 * ty + R22 * tz


@njit(cache=True, error_model="numpy")
def ranges_from_rays(
    dist: np.ndarray, cutoff_m: float, inside: bool, true_ranges: np.ndarray
) -> None:
    """True ranges (m) (n_rays,) from MuJoCo's ray distances ``dist`` (n_rays,) (m, -1 for no
    hit): ``inf`` for no hit or a hit beyond ``cutoff_m`` (m) (MuJoCo culls only whole geoms by
    the cutoff), and 0 for every ray when the origin is ``inside`` or on an obstacle, as
    ``world.shapes.cast_ray`` reads it (MuJoCo does not see a solid geom from inside it)."""
    for j in range(dist.shape[0]):
        t = dist[j]
        if inside:
            t = 0.0
        elif t < 0.0 or t > cutoff_m:
            t = np.inf
        true_ranges[j] = t


class MujocoPlant:
    """The scenario's vehicle and obstacles in MuJoCo, stepped under held inputs."""

    def __init__(self, vp: Any, kinds: np.ndarray, data: np.ndarray, dt_s: float,
                 radius_m: float) -> None:  # fmt: skip
        """Build the scene (``scene_mjcf``; ``vp`` VehicleParams, world arrays, ``dt_s`` s)."""
        import mujoco

        self.mujoco = mujoco
        self.vp = vp
        self.kinds, self.data_W = kinds, data
        self.xml = scene_mjcf(vp, kinds, data, dt_s, radius_m)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.body = self.model.body("vehicle").id
        self.qpos = self.data.qpos[0:7]
        self.qvel = self.data.qvel[0:6]
        self.xfrc = self.data.xfrc_applied[self.body]
        self.ctrl = self.data.ctrl
        # the laser's buffers (made at the first scan) and the ray call's form: MuJoCo 3.2 and
        # later take an optional array of surface normals before the ray count
        self._rays: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._pnt = np.zeros(3)
        self._group = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # obstacles: geom group 0
        self._with_normal = "normal" in (mujoco.mj_multiRay.__doc__ or "")
        mujoco.mj_forward(self.model, self.data)  # the static geoms placed for the rays
        # drag or a rotor gyroscopic term: a wrench recomputed at every step (held within it)
        self.state_terms = (
            any(
                getattr(vp, name) != 0.0
                for name in ("drag_x", "drag_y", "drag_z", "drag_p", "drag_q", "drag_r")
            )
            and vp.air_density_kg_per_m3 != 0.0
        ) or vp.rotor_inertia_kg_m2 * vp.rotor_speed_sum_rad_s != 0.0

    def reset(self, x: np.ndarray) -> None:
        """Put the vehicle at the model state ``x`` (12,) (SI)."""
        self.mujoco.mj_resetData(self.model, self.data)
        write_state(x, self.qpos, self.qvel)
        self.mujoco.mj_forward(self.model, self.data)

    def advance(self, x: np.ndarray, U1: float, U2: float, U3: float, U4: float,
                n_steps: int) -> None:  # fmt: skip
        """``n_steps`` MuJoCo steps under the inputs U1..U4 (N) held (the wrench recomputed
        from the state at every step), then the model state read back into ``x`` (12,)."""
        step, m, d = self.mujoco.mj_step, self.model, self.data
        qpos, qvel, xfrc, vp, ctrl = self.qpos, self.qvel, self.xfrc, self.vp, self.ctrl
        ctrl[0], ctrl[1] = U1, vp.arm_length_m * U2
        ctrl[2], ctrl[3] = vp.arm_length_m * U3, vp.yaw_moment_coeff_m * U4
        if self.state_terms:
            for _ in range(n_steps):
                apply_wrench(qpos, qvel, vp, xfrc)
                step(m, d)
        elif n_steps == 1:
            step(m, d)
        else:
            step(m, d, n_steps)
        read_state(qpos, qvel, x[S.PSI], x)

    def cast_rays(self, px: float, py: float, pz: float, tr: Trig, dirs_B: np.ndarray,
                  cutoff_m: float, true_ranges: np.ndarray) -> None:  # fmt: skip
        """The geometry of one laser scan, by MuJoCo: the true range (m) of every body-frame
        ray ``dirs_B`` (n_rays, 3), turned by the attitude ``tr``, from the position p (m),
        into ``true_ranges`` (n_rays,), cast by ``mj_multiRay`` against the obstacle geoms
        (the vehicle's own body excluded) out to ``cutoff_m`` (m); ``inf`` for no hit, 0 for
        every ray when p is inside or on an obstacle (``ranges_from_rays``). The static geoms
        never move, so the rays need no kinematics pass: the pose is the one given."""
        n = dirs_B.shape[0]
        if self._rays is None or self._rays[0].shape[0] != n:
            self._rays = (np.zeros((n, 3)), np.zeros(n, dtype=np.int32), np.zeros(n))
        dirs_W, geomid, dist = self._rays
        world_directions(tr, dirs_B, dirs_W)
        pnt = self._pnt
        pnt[0], pnt[1], pnt[2] = px, py, pz
        vec = dirs_W.reshape(-1)
        m, d, body, group = self.model, self.data, self.body, self._group
        if self._with_normal:
            self.mujoco.mj_multiRay(m, d, pnt, vec, group, 1, body, geomid, dist, None, n,
                                    cutoff_m)  # fmt: skip
        else:  # pragma: no cover - MuJoCo before 3.2
            self.mujoco.mj_multiRay(m, d, pnt, vec, group, 1, body, geomid, dist, n, cutoff_m)
        inside = nearest(self.kinds, self.data_W, px, py, pz)[1] <= 0.0
        ranges_from_rays(dist, cutoff_m, inside, true_ranges)
