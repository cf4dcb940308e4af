"""A body-mounted laser scanner and the estimate of rho and grad(rho) from one scan (design §10).

The scanner sits at the centre of mass and turns with the vehicle: its rays are fixed in the
body frame and rotated by R_WB. A scan is a ring (2D: one vertical row) or a block (3D:
horizontal x vertical rays over given fields of view). Each ray returns the range to the first
obstacle surface within ``max_range_m``, with Gaussian range noise and random dropouts; returns
below ``min_range_m`` are ignored or taken as contact. From a scan the potential field needs
``rho_real`` (the nearest return) and ``grad(rho)`` (the unit vector from that return's hit
point back to the vehicle, in the world frame); with no return there is no repulsion. Noise
and dropouts draw from the generator the caller passes (the run's own, seeded by
``laser.seed``). The report authors' Gazebo sensor, a preset of these settings, is design §6.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from quadfield.model import state as S
from quadfield.model.frames import Trig, rotation_from_trig
from quadfield.world.shapes import cast_ray

BELOW_MIN_IGNORE = 0
"""A return below the minimum range is dropped (the sensor cannot see that close)."""
BELOW_MIN_CONTACT = 1
"""A return below the minimum range is taken as contact (rho_real = 0)."""


class LaserParams(NamedTuple):
    """Settings of the scanner (SI units; angles in rad)."""

    min_range_m: float
    """Shortest range the sensor reports (m)."""
    max_range_m: float
    """Longest range the sensor reports (m); beyond it, no return."""
    noise_std_m: float
    """Standard deviation of the Gaussian range noise (m)."""
    dropout_probability: float
    """Probability that a ray returns nothing, independently per ray and scan."""
    below_min: int
    """BELOW_MIN_IGNORE or BELOW_MIN_CONTACT."""
    scan_every: int
    """Integration steps between scans; the last scan is held in between."""
    keep_every: int
    """Log every this many scans in the result (decimation)."""
    dt_s: float
    """Integration step (s), to time the logged scans."""
    seed: int
    """The scenario's ``laser.seed``: the run's generator of noise and dropouts is seeded with it
    (the generator itself is passed to ``scan``)."""


def ray_directions_B(
    horizontal_rays: int, vertical_rays: int, horizontal_fov_rad: float, vertical_fov_rad: float
) -> np.ndarray:
    """Unit ray directions in the body frame, shape (horizontal_rays * vertical_rays, 3).

    Horizontal angles span the field of view centred on body +x (a full turn, 2 pi, is
    sampled without repeating its end); vertical angles span ``vertical_fov_rad`` centred on
    the body xy plane (a single row lies in that plane). Row-major: vertical index outer.
    """
    if horizontal_rays < 1 or vertical_rays < 1:
        raise ValueError("a scan needs at least one ray in each direction")
    if math.isclose(horizontal_fov_rad, 2 * math.pi):
        azimuth = np.arange(horizontal_rays) * (2 * math.pi / horizontal_rays) - math.pi
    elif horizontal_rays == 1:
        azimuth = np.zeros(1)
    else:
        azimuth = np.linspace(-horizontal_fov_rad / 2, horizontal_fov_rad / 2, horizontal_rays)
    if vertical_rays == 1:
        elevation = np.zeros(1)
    else:
        elevation = np.linspace(-vertical_fov_rad / 2, vertical_fov_rad / 2, vertical_rays)
    el, az = np.meshgrid(elevation, azimuth, indexing="ij")
    dirs = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
    return np.ascontiguousarray(dirs.reshape(-1, 3))


@njit(cache=True, error_model="numpy")
def ray_cutoff(params: LaserParams) -> float:
    """How far a ray is cast (m): ``max_range_m`` plus six noise deviations, so that a return
    just beyond the maximum range can still be measured inside it."""
    return params.max_range_m + 6.0 * params.noise_std_m


@njit(cache=True, error_model="numpy")
def world_directions(tr: Trig, dirs_B: np.ndarray, dirs_W: np.ndarray) -> None:
    """The body-frame ray directions ``dirs_B`` (n_rays, 3) turned by R_WB of the attitude
    ``tr`` into ``dirs_W`` (n_rays, 3), the world frame (unit vectors)."""
    R = rotation_from_trig(tr)
    for j in range(dirs_B.shape[0]):
        bx, by, bz = dirs_B[j, 0], dirs_B[j, 1], dirs_B[j, 2]
        dirs_W[j, 0] = R[0] * bx + R[1] * by + R[2] * bz
        dirs_W[j, 1] = R[3] * bx + R[4] * by + R[5] * bz
        dirs_W[j, 2] = R[6] * bx + R[7] * by + R[8] * bz


@njit(cache=True, error_model="numpy")
def cast_rays(
    px: float,
    py: float,
    pz: float,
    tr: Trig,
    dirs_B: np.ndarray,
    kinds: np.ndarray,
    data: np.ndarray,
    cutoff_m: float,
    true_ranges: np.ndarray,
) -> None:
    """The geometry of one scan: the true range (m) of every ray from position p (m) with
    attitude ``tr`` into ``true_ranges`` (n_rays,), cast by ``world.shapes.cast_ray`` out to
    ``cutoff_m`` (m) (``ray_cutoff``); ``inf`` where a ray meets nothing within it, 0 for every
    ray when p is inside or on an obstacle."""
    R = rotation_from_trig(tr)
    for j in range(dirs_B.shape[0]):
        bx, by, bz = dirs_B[j, 0], dirs_B[j, 1], dirs_B[j, 2]
        dx = R[0] * bx + R[1] * by + R[2] * bz
        dy = R[3] * bx + R[4] * by + R[5] * bz
        dz = R[6] * bx + R[7] * by + R[8] * bz
        true_ranges[j] = cast_ray(kinds, data, px, py, pz, dx, dy, dz, cutoff_m)[0]


@njit(cache=True, error_model="numpy")
def measure(
    true_ranges: np.ndarray, params: LaserParams, rng: np.random.Generator, ranges: np.ndarray
) -> None:
    """The measurement of one scan: from the true ranges (m) (n_rays,) to the measured ones
    in ``ranges`` (n_rays,) (m; ``inf`` for no return; it may be ``true_ranges`` itself).

    Per ray, in ray order: a dropout with probability ``dropout_probability`` (one uniform draw
    when it is > 0), then, for a ray that returned, Gaussian noise of ``noise_std_m`` (one
    normal draw when it is > 0) with the range clamped at 0; a measured range beyond
    ``max_range_m`` is no return. The draws come from ``rng``, the run's own generator."""
    for j in range(true_ranges.shape[0]):
        t = true_ranges[j]
        if params.dropout_probability > 0.0 and rng.random() < params.dropout_probability:
            t = np.inf
        if math.isfinite(t) and params.noise_std_m > 0.0:
            t = max(t + params.noise_std_m * rng.standard_normal(), 0.0)
        if t > params.max_range_m:
            t = np.inf
        ranges[j] = t


@njit(cache=True, error_model="numpy")
def scan(
    px: float,
    py: float,
    pz: float,
    tr: Trig,
    dirs_B: np.ndarray,
    kinds: np.ndarray,
    data: np.ndarray,
    params: LaserParams,
    rng: np.random.Generator,
    ranges: np.ndarray,
) -> None:
    """One scan from position p (m) with attitude ``tr``: fills ``ranges`` (n_rays,) with the
    measured range of each ray (m), ``inf`` for no return: ``cast_rays`` out to
    ``ray_cutoff(params)``, then ``measure``. Noise and dropouts draw from ``rng``, the run's
    own generator."""
    cast_rays(px, py, pz, tr, dirs_B, kinds, data, ray_cutoff(params), ranges)
    measure(ranges, params, rng, ranges)


@njit(cache=True, error_model="numpy")
def nearest_return(ranges: np.ndarray, dirs_B: np.ndarray, tr: Trig, params: LaserParams) -> tuple:
    """Estimate from one scan: (rho_real (m), gx, gy, gz): the nearest valid return and the unit
    vector from its hit point back to the vehicle in the world frame. ``rho_real = inf`` (no
    repulsion) when nothing valid returned; 0 when a return below the minimum range counts as
    contact."""
    best, jbest = np.inf, -1
    contact = False
    for j in range(ranges.shape[0]):
        r = ranges[j]
        if not math.isfinite(r):
            continue
        if r < params.min_range_m:
            if params.below_min == BELOW_MIN_CONTACT:
                contact = True
                if r < best:
                    best, jbest = r, j
            continue
        if r < best:
            best, jbest = r, j
    if jbest < 0:
        return np.inf, 0.0, 0.0, 0.0
    R = rotation_from_trig(tr)
    bx, by, bz = dirs_B[jbest, 0], dirs_B[jbest, 1], dirs_B[jbest, 2]
    gx = -(R[0] * bx + R[1] * by + R[2] * bz)
    gy = -(R[3] * bx + R[4] * by + R[5] * bz)
    gz = -(R[6] * bx + R[7] * by + R[8] * bz)
    return (0.0 if contact else best), gx, gy, gz


@njit(cache=True, error_model="numpy")
def take_scan(
    k: int,
    x: np.ndarray,
    xm: np.ndarray,
    tr: Trig,
    params: LaserParams,
    dirs_B: np.ndarray,
    rng: np.random.Generator,
    ranges: np.ndarray,
    sense: np.ndarray,
    scan_log: np.ndarray,
) -> int:
    """Everything of a scan at step ``k`` after its geometry, whoever cast the rays.

    ``ranges`` (n_rays,) holds the true ranges (m) on entry (``cast_rays``, or MuJoCo's ray
    casting on the ``mujoco`` plant) and the measured ones on return (``measure``, drawing
    from the run's generator ``rng``); the estimate (``nearest_return``: rho_real (m) and the
    unit gradient) goes into ``sense`` (4,); the scan is logged into ``scan_log`` (time (s),
    position x[:3] (m), roll-pitch-yaw of ``xm`` (rad), ranges (m)) when it is one to keep
    (every ``keep_every``-th, while the log has room). ``tr`` is the attitude the rays were
    turned by. Returns 1 when logged, else 0."""
    measure(ranges, params, rng, ranges)
    rho_real, gx, gy, gz = nearest_return(ranges, dirs_B, tr, params)
    sense[0], sense[1], sense[2], sense[3] = rho_real, gx, gy, gz
    scan_index = k // params.scan_every
    if scan_index % params.keep_every != 0:
        return 0
    slot = scan_index // params.keep_every
    if slot >= scan_log.shape[0]:
        return 0
    scan_log[slot, 0] = k * params.dt_s
    for i in range(3):
        scan_log[slot, 1 + i] = x[i]
        scan_log[slot, 4 + i] = xm[S.PHI + i]
    for j in range(ranges.shape[0]):
        scan_log[slot, 7 + j] = ranges[j]
    return 1
