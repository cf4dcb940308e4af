"""What a live run shows at one instant: the ``Snapshot`` every viewer and recorder reads.

A snapshot is a value: its arrays are copies, so a viewer on another thread can hold it while
the run flies on. Units are SI; angles in rad; the world frame is z up (design §1).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class ScanFrame(NamedTuple):
    """One laser scan: where it was taken and what each ray returned."""

    t_s: float
    """Time of the scan (s)."""
    position_m: np.ndarray
    """(3,) position of the scanner (the vehicle's centre of mass) at the scan (m)."""
    rpy_rad: np.ndarray
    """(3,) roll, pitch, yaw of the vehicle at the scan (rad)."""
    ranges_m: np.ndarray
    """(n_rays,) measured ranges (m); inf where a ray returned nothing."""
    dirs_B: np.ndarray
    """(n_rays, 3) unit ray directions in the body frame (row-major: vertical index outer)."""
    pattern: str
    """"ring" (one horizontal row) or "block" (horizontal x vertical)."""
    horizontal_rays: int
    """Rays per row."""
    vertical_rays: int
    """Rows (1 for a ring)."""
    horizontal_fov_rad: float
    """Horizontal field of view (rad), centred on body +x."""
    vertical_fov_rad: float
    """Vertical field of view (rad), centred on the body xy plane."""
    min_range_m: float
    """Shortest range the sensor reports (m)."""
    max_range_m: float
    """Longest range the sensor reports (m)."""


class Snapshot(NamedTuple):
    """The state of a live run after a control tick."""

    t_s: float
    """Simulated time (s)."""
    state: np.ndarray
    """(14,) x, y, z (m), phi, theta, psi (rad), vx, vy, vz (m/s, world), p, q, r (rad/s,
    body), U1 (N), eta (N/s): the model view (``model.state`` layout)."""
    inputs: np.ndarray
    """(4,) U1 (N), U2, U3, U4 (N): the inputs the plant got."""
    forces_N: np.ndarray
    """(4,) rotor forces F1..F4 (N)."""
    rho_m: float
    """Clearance rho (m): distance to the nearest obstacle surface minus the radius; inf with
    no obstacle."""
    rho_est_m: float
    """The clearance the guidance used (m): rho with exact sensing, the last scan's with the
    laser; inf when nothing is seen."""
    goal: tuple
    """(x, y, z (m), psi (rad)) of the current goal."""
    kinds: np.ndarray
    """(n,) obstacle kinds of the current world (``world.shapes``)."""
    data: np.ndarray
    """(n, 16) obstacle rows of the current world (``world.shapes`` layout, m)."""
    radius_m: float
    """The vehicle's bounding-sphere radius r (m)."""
    rho_max_m: float
    """The repulsion's influence distance (m): it acts within rho_max of the C-obstacles."""
    scan: ScanFrame | None
    """The latest scan (None with exact sensing or before the first)."""
    status: str
    """The run's status so far ("completed" while it flies without event; see design §12)."""
    plant: str
    """"model", "chain" or "mujoco"."""
    scenario: str
    """The scenario's name."""
