"""The compile step: a validated scenario and a plant -> the run's specification (``RunSpec``).

Built once per run, from the same converters the scenario's validation runs
(``scenario.checks``), so what validates is what flies. The stage records chosen here are
what the compiled loop specializes on (one compilation per combination of record types).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from quadfield.control.linear import coefficients_from_poles
from quadfield.errors import InputError
from quadfield.model import state as S
from quadfield.scenario.checks import (
    as_poles,
    build_reference,
    control_period,
    field_gains,
    obstacle_arrays,
    steps_ratio,
)
from quadfield.scenario.loader import checked
from quadfield.scenario.schema import Limits, Scenario
from quadfield.sensors.laser import (
    BELOW_MIN_CONTACT,
    BELOW_MIN_IGNORE,
    LaserParams,
    ray_directions_B,
)
from quadfield.sim import signals as G
from quadfield.sim.closed_loop import LoopConfig, RunSpec, Scratch, World, scratch
from quadfield.sim.driver import Outputs
from quadfield.sim.stages import (
    Allocation,
    ChainPlant,
    ExactSensor,
    FeedbackLinearization,
    FieldPlanner,
    FieldSumPlanner,
    InputSaturation,
    LaserSensor,
    ModelPlant,
    NoFilter,
    RotorClamp,
    SaturatedFeedbackLinearization,
    TrackingPlanner,
)
from quadfield.sim.status import DIVERGENCE_FACTOR, Plant

TRAPPED_SPEED_MPS = 1e-3
"""A field run that ends slower than this (m/s), away from the goal, is trapped."""


class CompiledRun(NamedTuple):
    """A run ready to fly: its spec, initial state and buffers, and where it came from."""

    scenario: Scenario
    """The validated scenario."""
    plant: Plant
    """The plant flown."""
    spec: RunSpec
    """What the compiled loop takes."""
    x0: np.ndarray
    """(14,) initial state (``model.state`` layout of the plant)."""
    scratch: Scratch
    """Work arrays."""
    outputs: Outputs
    """Rows, metrics and scan log, to be filled."""
    rng: np.random.Generator
    """The run's own random generator (laser noise and dropouts), seeded by ``laser.seed``."""


def as_plant(plant: Any, where: str = "simulate", key: str | None = "plant") -> Plant:
    """``plant`` ("model", "chain" or a ``Plant``) as a ``Plant`` (its state: 14 entries, SI);
    InputError naming ``where`` and ``key`` otherwise."""
    try:
        return Plant(plant)
    except ValueError:
        names = ", ".join(p.value for p in Plant)
        raise InputError(where, key, f"unknown plant {plant!r}; use one of: {names}") from None


def loop_config(scenario: Scenario, vp: Any) -> LoopConfig:
    """The loop's settings (s, m, N, rad) from the scenario's steps, tolerances and limits."""
    n_steps = steps_ratio(scenario.duration_s, scenario.dt_s)
    every = steps_ratio(scenario.output_dt_s, scenario.dt_s)
    if n_steps is None or every is None:  # refused by validation
        raise InputError(f"scenario '{scenario.name}'", "dt_s", "steps do not divide the run")
    lim, default = scenario.limits, Limits()
    weight = vp.mass_kg * vp.gravity_m_per_s2
    max_thrust = lim.max_thrust_to_weight * weight
    window = 0
    if scenario.guidance == "field" and lim.progress_window_s > 0:
        window = max(1, round(lim.progress_window_s / scenario.dt_s))
    return LoopConfig(
        dt_s=scenario.dt_s,
        n_steps=n_steps,
        output_every=every,
        goal_tolerance_m=scenario.tolerances.goal_m,
        goal_yaw_tolerance_rad=scenario.tolerances.goal_yaw_rad,
        divergence_m=lim.divergence_m,
        max_speed_mps=lim.max_speed_mps,
        max_tilt_rad=lim.max_tilt_rad,
        max_thrust_N=max_thrust,
        max_rate_radps=lim.max_rate_radps,
        # DIVERGENCE_FACTOR times the larger of the limit and its default: a tighter flag never
        # stops a run
        diverge_speed_mps=_beyond(lim.max_speed_mps, default.max_speed_mps),
        diverge_tilt_rad=_beyond(lim.max_tilt_rad, default.max_tilt_rad),
        diverge_thrust_N=_beyond(max_thrust, default.max_thrust_to_weight * weight),
        diverge_rate_radps=_beyond(lim.max_rate_radps, default.max_rate_radps),
        progress_window_steps=window,
        min_progress_m=lim.min_progress_m,
        trap_distance_m=lim.trap_distance_m,
        trapped_speed_mps=TRAPPED_SPEED_MPS,
    )


def _beyond(limit: float, default: float) -> float:
    """The divergence bound of a plausibility limit (its units): ``DIVERGENCE_FACTOR`` times
    the larger of the limit and its default."""
    return DIVERGENCE_FACTOR * max(limit, default)


def laser_sensor(scenario: Scenario) -> tuple[LaserSensor, int]:
    """The scanner record (ray directions (n_rays, 3), ranges in m) and the number of scans its
    log keeps."""
    las = scenario.laser
    scan_every = max(1, round(1.0 / (las.rate_hz * scenario.dt_s)))
    n_scans = scenario.duration_s / (scan_every * scenario.dt_s) + 1
    keep_every = max(1, math.ceil(n_scans / las.keep_scans)) if las.keep_scans else 1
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
    vertical = 1 if las.pattern == "ring" else las.vertical_rays
    dirs = ray_directions_B(
        las.horizontal_rays, vertical, las.horizontal_fov_rad, las.vertical_fov_rad
    )
    kept = min(las.keep_scans, math.ceil(n_scans / keep_every))
    return LaserSensor(params, dirs, scenario.navigation.radius_m), kept


def tracking_planner(scenario: Scenario) -> TrackingPlanner:
    """The reference and the (4, 4) tracking gains c[i, j] of eq. (21) (yaw row: c0, c1, 0, 0)."""
    tr = scenario.tracking
    assert tr is not None  # validation requires it
    gains_c = np.zeros((4, 4))
    gains_c[:3, :] = coefficients_from_poles(as_poles(tr.poles_position))
    gains_c[3, :2] = coefficients_from_poles(as_poles(tr.poles_yaw))
    return TrackingPlanner(build_reference(tr.reference), gains_c)


def saturation_stages(
    sat: Any, vp: Any, limits: Limits
) -> tuple[SaturatedFeedbackLinearization, InputSaturation]:
    """The controller and allocation records of a ``[saturation]`` table (N, N m): the thrust
    band with anti-windup, and the torque bound as bounds on U2, U3 (over the arm length l) and
    U4 (over the yaw moment coefficient d)."""
    lo, hi = float(sat.thrust_min_N), float(sat.thrust_max_N)
    tau = math.inf if sat.torque_max_N_m is None else float(sat.torque_max_N_m)
    controller = SaturatedFeedbackLinearization(vp, limits.min_thrust_N, limits.min_cos, lo, hi)
    arm, d = vp.arm_length_m, vp.yaw_moment_coeff_m
    allocation = InputSaturation(lo, hi, tau / arm, tau / arm, tau / d if d > 0 else math.inf)
    return controller, allocation


def initial_state(scenario: Scenario, plant: Plant, vp: Any) -> np.ndarray:
    """Start at rest, hovering: U1 = m g, eta = 0 (model) or zero derivatives (chain), (14,)."""
    x0 = np.zeros(S.N_EXTENDED)
    x0[:3] = scenario.start.position_m
    if plant == Plant.MODEL:
        x0[S.PSI] = scenario.start.yaw_rad
        x0[S.U1] = vp.mass_kg * vp.gravity_m_per_s2
    else:
        x0[S.C_PSI] = scenario.start.yaw_rad
    return x0


def compile_run(scenario: Scenario, plant: Any = Plant.MODEL) -> CompiledRun:
    """The run of ``scenario`` on ``plant``: validated (a scenario derived without validation
    is validated here, refused like ``load_scenario`` refuses it), every stage chosen, every
    buffer allocated (rows (n_out, 25), SI). Raises InputError."""
    plant = as_plant(plant)
    # the MuJoCo plant flies the model's controller: its run is the model's, stepped elsewhere
    kernel_plant = Plant.MODEL if plant == Plant.MUJOCO else plant
    scenario = checked(scenario)
    where = f"scenario '{scenario.name}'"
    vp = scenario._vehicle
    kinds, data = obstacle_arrays(scenario)
    goal = (*map(float, scenario.goal.position_m), float(scenario.goal.yaw_rad))
    kept = 0
    sensor: ExactSensor | LaserSensor
    if scenario.sensing == "laser":
        sensor, kept = laser_sensor(scenario)
    else:
        sensor = ExactSensor(scenario.navigation.radius_m)
    planner: FieldPlanner | FieldSumPlanner | TrackingPlanner
    if scenario.guidance == "tracking":
        planner = tracking_planner(scenario)
    elif scenario.navigation.repulsion == "sum":
        planner = FieldSumPlanner(field_gains(scenario), goal)
    else:
        planner = FieldPlanner(field_gains(scenario), goal)
    if kernel_plant == Plant.CHAIN and control_period(scenario) is not None:
        raise InputError(
            where,
            "controller",
            "the chain plant integrates the command itself: a sampled controller (rate_hz, "
            "finite-difference derivatives, velocity noise) needs the model or mujoco plant",
        )
    for table in ("rotor_limits", "saturation"):
        if getattr(scenario, table) is not None and kernel_plant == Plant.CHAIN:
            raise InputError(
                where,
                table,
                "the chain plant integrates the command itself and has no inputs to limit; "
                "fly it on the model or mujoco plant",
            )
    allocation: Allocation | RotorClamp | InputSaturation = Allocation()
    if scenario.rotor_limits is not None:
        lim = scenario.rotor_limits
        allocation = RotorClamp(float(lim.min_force_N), float(lim.max_force_N))
    plant_stage = ModelPlant(vp) if kernel_plant == Plant.MODEL else ChainPlant(vp)
    controller: FeedbackLinearization | SaturatedFeedbackLinearization
    lims = scenario.limits
    controller = FeedbackLinearization(vp, lims.min_thrust_N, lims.min_cos)
    if scenario.saturation is not None:
        controller, allocation = saturation_stages(scenario.saturation, vp, lims)
    cfg = loop_config(scenario, vp)
    spec = RunSpec(
        cfg, World(kinds, data), goal, sensor, planner, NoFilter(), controller, allocation,
        plant_stage,
    )  # fmt: skip
    n_rays = sensor.dirs_B.shape[0] if isinstance(sensor, LaserSensor) else 1
    n_rows = cfg.n_steps // cfg.output_every + 1
    outputs = Outputs(
        np.zeros((n_rows, G.N_COLUMNS)),
        np.zeros(G.N_METRICS),
        np.full((kept, 7 + n_rays), np.nan),
    )
    rng = np.random.default_rng(scenario.laser.seed)
    x0 = initial_state(scenario, kernel_plant, vp)
    return CompiledRun(scenario, plant, spec, x0, scratch(n_rays), outputs, rng)
