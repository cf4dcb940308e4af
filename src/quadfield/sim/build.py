"""Assemble the compiled loop's inputs from a validated scenario (done once per run)."""

from __future__ import annotations

from typing import Any

import numpy as np

from quadfield.control import references as refs
from quadfield.control.linear import coefficients_from_poles
from quadfield.model import state as S
from quadfield.scenario.schema import Scenario, steps_ratio
from quadfield.sensors.laser import (
    BELOW_MIN_CONTACT,
    BELOW_MIN_IGNORE,
    LaserParams,
    ray_directions_B,
)
from quadfield.sim.loop import (
    ChainPlant,
    FieldGuidance,
    LaserFieldGuidance,
    LoopConfig,
    ModelPlant,
    TrackingGuidance,
)
from quadfield.vehicles.params import VehicleParams

PLANTS: dict[str, ModelPlant | ChainPlant] = {"model": ModelPlant(), "chain": ChainPlant()}
"""The plant stage of the loop by name."""


def build_reference(spec: Any) -> refs.Reference:
    """A ``control.references.Reference`` (positions in m, yaw in rad, times in s) from a
    scenario's ``[tracking.reference]`` table."""
    if spec.type == "hold":
        return refs.hold(np.array(spec.position_m), spec.yaw_rad)
    if spec.type == "line":
        return refs.line(
            np.array(spec.start_m),
            np.array(spec.end_m),
            start_yaw_rad=spec.start_yaw_rad,
            end_yaw_rad=spec.end_yaw_rad,
            t_start_s=spec.t_start_s,
            duration_s=spec.duration_s,
        )
    if spec.type == "circle":
        return refs.circle(
            np.array(spec.center_m),
            spec.radius_m,
            spec.period_s,
            yaw_rad=spec.yaw_rad,
            phase_rad=spec.phase_rad,
            t_start_s=spec.t_start_s,
        )
    return refs.waypoints(np.array(spec.points), np.array(spec.times_s))


def tracking_arrays(scenario: Scenario) -> tuple[refs.Reference, np.ndarray]:
    """The reference and the (4, 4) tracking gains c[i, j] of eq. (21) (yaw row: c0, c1, 0, 0).

    Without tracking guidance: a hold at the goal and zero gains (unused by the loop).
    """
    from quadfield.scenario.loader import as_poles

    gains_c = np.zeros((4, 4))
    if scenario.guidance != "tracking" or scenario.tracking is None:
        goal = scenario.goal
        return refs.hold(np.array(goal.position_m), goal.yaw_rad), gains_c
    tr = scenario.tracking
    c_pos = coefficients_from_poles(as_poles(tr.poles_position))
    c_yaw = coefficients_from_poles(as_poles(tr.poles_yaw))
    gains_c[:3, :] = c_pos
    gains_c[3, :2] = c_yaw
    return build_reference(tr.reference), gains_c


def stages(
    scenario: Scenario, plant: str
) -> tuple[ModelPlant | ChainPlant, FieldGuidance | TrackingGuidance | LaserFieldGuidance]:
    """The plant and guidance stages the loop is assembled from (it compiles once per pair);
    their states are 14 entries, shape (14,), in SI units."""
    guidance: FieldGuidance | TrackingGuidance | LaserFieldGuidance
    if scenario.guidance == "tracking":
        guidance = TrackingGuidance()
    elif scenario.sensing == "laser":
        guidance = LaserFieldGuidance()
    else:
        guidance = FieldGuidance()
    return PLANTS[plant], guidance


def laser_arrays(scenario: Scenario) -> tuple[np.ndarray, LaserParams, np.ndarray]:
    """The scanner for the loop: ray directions in the body frame (n_rays, 3), its LaserParams
    and an empty scan log (kept scans, 7 + n_rays) with rows [t (s), x, y, z (m), phi, theta,
    psi (rad), ranges (m)...]. With exact sensing: one dummy ray and an empty log."""
    las = scenario.laser
    exact = scenario.sensing != "laser"
    scan_every = 1 if exact else max(1, round(1.0 / (las.rate_hz * scenario.dt_s)))
    n_scans = scenario.duration_s / (scan_every * scenario.dt_s) + 1
    keep_every = max(1, int(np.ceil(n_scans / las.keep_scans))) if las.keep_scans else 1
    params = LaserParams(
        min_range_m=las.min_range_m,
        max_range_m=las.max_range_m,
        noise_std_m=las.noise_std_m,
        dropout_probability=las.dropout_probability,
        below_min=BELOW_MIN_CONTACT if las.below_min_range == "contact" else BELOW_MIN_IGNORE,
        scan_every=scan_every,
        keep_every=keep_every,
        dt_s=scenario.dt_s,
        seed=las.seed,
    )
    if exact:
        return np.zeros((1, 3)), params, np.zeros((0, 8))
    vertical = 1 if las.pattern == "ring" else las.vertical_rays
    dirs = ray_directions_B(
        las.horizontal_rays, vertical, las.horizontal_fov_rad, las.vertical_fov_rad
    )
    kept = min(las.keep_scans, int(np.ceil(n_scans / keep_every)))
    return dirs, params, np.full((kept, 7 + dirs.shape[0]), np.nan)


def loop_config(scenario: Scenario) -> LoopConfig:
    """The loop's settings: steps (s), guards (N, m)."""
    n_steps = steps_ratio(scenario.duration_s, scenario.dt_s)
    every = steps_ratio(scenario.output_dt_s, scenario.dt_s)
    assert n_steps is not None and every is not None, "checked by load_scenario"
    return LoopConfig(
        dt_s=scenario.dt_s,
        n_steps=n_steps,
        output_every=every,
        min_thrust_N=scenario.limits.min_thrust_N,
        min_cos=scenario.limits.min_cos,
        goal_tolerance_m=scenario.tolerances.goal_m,
        goal_yaw_tolerance_rad=scenario.tolerances.goal_yaw_rad,
        divergence_m=scenario.limits.divergence_m,
    )


def initial_state(scenario: Scenario, plant: str, vp: VehicleParams) -> np.ndarray:
    """Start at rest, hovering: U1 = m g, eta = 0 (model) or zero derivatives (chain)."""
    x0 = np.zeros(S.N_EXTENDED)
    x0[:3] = scenario.start.position_m
    if plant == "model":
        x0[S.PSI] = scenario.start.yaw_rad
        x0[S.U1] = vp.mass_kg * vp.gravity_m_per_s2
    else:
        x0[S.C_PSI] = scenario.start.yaw_rad
    return x0
