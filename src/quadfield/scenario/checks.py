"""What a scenario must satisfy beyond its types (design §13), and the records it converts to.

``check_scenario`` runs inside ``Scenario``'s own validation (a pydantic model validator), so
``Scenario.model_validate`` refuses everything ``load_scenario`` and the CLI refuse, with the
same message. It raises ``ScenarioCheckError`` naming the key; the converters here (vehicle,
field gains, reference, obstacles) are the ones the run's compile step uses, so what
validates is what runs.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from quadfield.control import references as refs
from quadfield.control.linear import coefficients_from_poles, is_hurwitz
from quadfield.errors import InputError
from quadfield.navigation.potential import FieldGains, closed_loop_polynomials
from quadfield.scenario.schema import steps_ratio
from quadfield.vehicles.params import VehicleParams, check_params, load_preset
from quadfield.world.obstacles import describe, distance_to, world_arrays

if TYPE_CHECKING:
    from quadfield.scenario.schema import Scenario

MAX_DT_S = 0.01
"""Largest integration step accepted (s): the controller runs at every RK4 stage."""
MAX_DT_TIMES_POLE = 0.5
"""dt times the fastest obstacle-free closed-loop pole must stay below this (accuracy)."""
MIN_DT_S = 1e-6
"""Smallest integration step accepted (s)."""
MAX_STEPS = 10**9
"""Most integration steps in one run (about a quarter of an hour of computing here)."""
MAX_ROWS = 10**7
"""Most stored output rows in one run (about 2 GB of memory)."""
MAX_RAYS = 1_000_000
"""Most rays in one scan."""


class ScenarioCheckError(ValueError):
    """A scenario that cannot run: ``key`` (dotted, or None) and ``problem`` (one line)."""

    def __init__(self, key: str | None, problem: str) -> None:
        self.key = key
        self.problem = problem
        super().__init__(f"key '{key}': {problem}" if key else problem)


# ---------------------------------------------------------------------------------------------
# converters (also used by the run's compile step)


def vehicle_params(scenario: Scenario) -> VehicleParams:
    """The scenario's vehicle: its preset with the scenario's overrides applied, checked.
    Raises ScenarioCheckError naming ``vehicle.preset`` or the overridden key."""
    try:
        preset = load_preset(scenario.vehicle.preset)
    except InputError as exc:
        detail = (
            exc.problem
            if exc.key in (None, "vehicle.preset")
            else f"key '{exc.key}': {exc.problem}"
        )
        raise ScenarioCheckError(
            "vehicle.preset", f"{scenario.vehicle.preset!r}: {detail}"
        ) from None
    overrides = {
        k: v for k, v in scenario.vehicle.model_dump(exclude={"preset"}).items() if v is not None
    }
    params = preset.params._replace(**overrides)
    try:
        check_params(
            params,
            physical=preset.physical,
            where="vehicle",
            max_torque_roll_pitch_N_m=preset.max_torque_roll_pitch_N_m,
            max_torque_yaw_N_m=preset.max_torque_yaw_N_m,
        )
    except InputError as exc:
        key = f"vehicle.{exc.key}" if exc.key and not exc.key.startswith("vehicle") else exc.key
        raise ScenarioCheckError(key, exc.problem) from None
    return params


def field_gains(scenario: Scenario) -> FieldGains:
    """The scenario's potential-field gains as the record the loop takes (SI units)."""
    g, n = scenario.gains, scenario.navigation
    return FieldGains(
        k_a=g.k_a,
        k_r=g.k_r,
        k_y=g.k_y,
        k_vel=g.k_vel,
        k_acc=g.k_acc,
        k_jerk=g.k_jerk,
        k_psi=g.k_psi,
        rho_max_m=n.rho_max_m,
        radius_m=n.radius_m,
        rho_floor_m=n.rho_floor_m,
        sum_obstacles=n.repulsion == "sum",
    )


def as_poles(poles: Sequence[Any]) -> np.ndarray:
    """Scenario poles (numbers or [re, im], rad/s) as a complex array."""
    return np.array([complex(p[0], p[1]) if isinstance(p, tuple | list) else p for p in poles])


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


def obstacle_arrays(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The obstacles as ``(kinds (n,), data (n, ROW))`` (m); ScenarioCheckError names the
    obstacle whose geometry is impossible."""
    try:
        return world_arrays(scenario.obstacles)
    except ValueError as exc:
        index = getattr(exc, "index", None)
        problem = getattr(exc, "problem", str(exc))
        raise ScenarioCheckError(
            f"obstacles.{index}" if index is not None else "obstacles", problem
        ) from None


# ---------------------------------------------------------------------------------------------
# the checks

_POSITION_POLY = "s^4 + k_jerk s^3 + k_acc s^2 + k_vel s + k_a"
_YAW_POLY = "s^2 + k_psi s + k_y"


def _format_roots(roots: np.ndarray) -> str:
    parts = []
    for r in roots:
        parts.append(
            f"{r.real:.4g}{r.imag:+.4g}j" if abs(r.imag) > 1e-12 * abs(r) else f"{r.real:.4g}"
        )
    return ", ".join(parts)


def _unstable_message(poly: np.ndarray, name: str) -> str:
    """One line: which obstacle-free polynomial is not Hurwitz, its unstable roots, the rule."""
    with np.errstate(all="ignore"):
        roots = np.roots(poly) if np.all(np.isfinite(poly)) else np.array([])
    bad = roots[roots.real >= -1e-6 * np.abs(roots)]
    rule = (
        "every gain > 0 and k_jerk k_acc > k_vel and k_jerk k_acc k_vel > k_vel^2 + k_jerk^2 k_a"
        if name == _POSITION_POLY
        else "k_psi > 0 and k_y > 0"
    )
    where_roots = (
        f"; offending roots (Re >= 0 or damping below 1e-6): {_format_roots(bad)}"
        if bad.size
        else ""
    )
    label = "position" if name == _POSITION_POLY else "yaw"
    return f"the obstacle-free closed loop is unstable: its {label} polynomial {name} is not Hurwitz (needs {rule}){where_roots}"


@functools.lru_cache(maxsize=4096)
def _fastest_field_pole(gains: FieldGains) -> float:
    """``fastest_pole`` of field guidance with ``gains`` (rad/s), computed once per gain set
    (a sweep checks thousands of scenarios with a few)."""
    pos, yaw = closed_loop_polynomials(gains)
    for poly, name in ((pos, _POSITION_POLY), (yaw, _YAW_POLY)):
        if not is_hurwitz(poly[::-1][:-1]):
            raise ScenarioCheckError("gains", _unstable_message(poly, name))
    roots = np.concatenate([np.roots(pos), np.roots(yaw)])
    return float(np.max(np.abs(roots))) if roots.size else 0.0


def fastest_pole(scenario: Scenario) -> float:
    """The fastest obstacle-free closed-loop pole (rad/s) of the scenario's guidance; refuses
    unstable gains and impossible tracking poles."""
    if scenario.guidance == "field":
        return _fastest_field_pole(field_gains(scenario))
    else:
        if scenario.tracking is None:
            raise ScenarioCheckError("tracking", "guidance = 'tracking' needs a [tracking] table")
        roots_list = []
        for key in ("poles_position", "poles_yaw"):
            poles = as_poles(getattr(scenario.tracking, key))
            try:
                coefficients_from_poles(poles)
            except ValueError as exc:
                raise ScenarioCheckError(f"tracking.{key}", str(exc)) from None
            roots_list.append(poles)
        roots = np.concatenate(roots_list)
    return float(np.max(np.abs(roots))) if roots.size else 0.0


def _check_steps(scenario: Scenario) -> None:
    if scenario.dt_s > MAX_DT_S:
        raise ScenarioCheckError("dt_s", f"{scenario.dt_s} s is too large: at most {MAX_DT_S} s")
    if scenario.dt_s < MIN_DT_S:
        raise ScenarioCheckError("dt_s", f"{scenario.dt_s} s is too small: at least {MIN_DT_S} s")
    steps = scenario.duration_s / scenario.dt_s
    if steps > MAX_STEPS:
        raise ScenarioCheckError(
            "duration_s",
            f"{scenario.duration_s} s at dt_s = {scenario.dt_s} s is {steps:.3g} steps; at most {MAX_STEPS:.0e} per run",
        )
    rows = scenario.duration_s / scenario.output_dt_s
    if rows > MAX_ROWS:
        raise ScenarioCheckError(
            "output_dt_s",
            f"{scenario.duration_s} s stored every {scenario.output_dt_s} s is {rows:.3g} rows; "
            f"at most {MAX_ROWS:.0e}: raise output_dt_s",
        )
    fastest = fastest_pole(scenario)
    if scenario.dt_s * fastest > MAX_DT_TIMES_POLE:
        raise ScenarioCheckError(
            "dt_s",
            f"{scenario.dt_s} s is too large for the closed loop's fastest pole "
            f"({fastest:.3g} rad/s): need dt_s <= {MAX_DT_TIMES_POLE / fastest:.3g} s",
        )
    if steps_ratio(scenario.output_dt_s, scenario.dt_s) is None:
        raise ScenarioCheckError(
            "output_dt_s",
            f"{scenario.output_dt_s} s is not a whole multiple of dt_s = {scenario.dt_s} s",
        )
    if steps_ratio(scenario.duration_s, scenario.output_dt_s) is None:
        raise ScenarioCheckError(
            "duration_s",
            f"{scenario.duration_s} s is not a whole multiple of output_dt_s = {scenario.output_dt_s} s",
        )


def _check_reference(scenario: Scenario) -> None:
    """Reference durations and time gaps must span at least one integration step."""
    if scenario.guidance != "tracking" or scenario.tracking is None:
        return
    ref, dt_s = scenario.tracking.reference, scenario.dt_s
    spans: list[tuple[str, float]] = []
    if ref.type == "line":
        spans = [("duration_s", ref.duration_s)]
    elif ref.type == "circle":
        spans = [("period_s", ref.period_s)]
    elif ref.type == "waypoints":
        spans = [("times_s", b - a) for a, b in zip(ref.times_s, ref.times_s[1:], strict=False)]
    for key, span in spans:
        if not span >= dt_s:
            raise ScenarioCheckError(
                f"tracking.reference.{key}",
                f"spans {span:.3g} s, less than one step (dt_s = {dt_s} s)"
                + ("; times must increase" if span <= 0 else ""),
            )
    try:
        build_reference(ref)
    except ValueError as exc:
        raise ScenarioCheckError("tracking.reference", str(exc)) from None


def _check_laser(scenario: Scenario) -> None:
    """The scanner settings must be possible (only checked when the laser is used)."""
    if scenario.sensing != "laser":
        return
    las = scenario.laser
    if scenario.guidance == "tracking":
        raise ScenarioCheckError(
            "sensing", "laser sensing feeds the potential field; tracking guidance does not use it"
        )
    if scenario.navigation.repulsion == "sum":
        raise ScenarioCheckError(
            "navigation.repulsion",
            "'sum' needs every obstacle's distance: use sensing = 'exact' (the laser senses the "
            "nearest return only)",
        )
    if not las.min_range_m < las.max_range_m:
        raise ScenarioCheckError(
            "laser.min_range_m",
            f"{las.min_range_m} m must be below max_range_m = {las.max_range_m} m",
        )
    if las.rate_hz * scenario.dt_s > 1.0 + 1e-9:
        raise ScenarioCheckError(
            "laser.rate_hz",
            f"{las.rate_hz} Hz is faster than the integration step allows (at most {1 / scenario.dt_s:g} Hz)",
        )
    if las.pattern == "ring" and las.vertical_rays != 1:
        raise ScenarioCheckError(
            "laser.vertical_rays", 'a ring scan has one vertical ray; use pattern = "block"'
        )
    if las.horizontal_rays * (las.vertical_rays if las.pattern == "block" else 1) > MAX_RAYS:
        raise ScenarioCheckError("laser.horizontal_rays", f"more than {MAX_RAYS:.0e} rays per scan")


def _check_rotor_limits(scenario: Scenario) -> None:
    lim = scenario.rotor_limits
    if lim is not None and not lim.min_force_N < lim.max_force_N:
        raise ScenarioCheckError(
            "rotor_limits.min_force_N",
            f"{lim.min_force_N} N must be below max_force_N = {lim.max_force_N} N",
        )


def _check_saturation(scenario: Scenario, vp: VehicleParams) -> None:
    """The thrust band must hold the hover thrust (the run starts hovering), and it cannot be
    combined with a rotor clamp (both limit what reaches the plant, design §6)."""
    sat = scenario.saturation
    if sat is None:
        return
    if scenario.rotor_limits is not None:
        raise ScenarioCheckError(
            "saturation",
            "cannot be combined with [rotor_limits]: give the limits as rotor forces or as "
            "thrust and torques, not both",
        )
    weight = vp.mass_kg * vp.gravity_m_per_s2
    if not sat.thrust_min_N < weight < sat.thrust_max_N:
        raise ScenarioCheckError(
            "saturation.thrust_max_N" if weight >= sat.thrust_max_N else "saturation.thrust_min_N",
            f"the band [{sat.thrust_min_N:g}, {sat.thrust_max_N:g}] N must hold the hover "
            f"thrust m g = {weight:.6g} N",
        )


def control_period(scenario: Scenario) -> float | None:
    """The sampled controller's period (s): 1 / ``controller.rate_hz``, ``dt_s`` for a sampled
    controller without a rate, None for the continuous one (design §11.6)."""
    ctl = scenario.controller
    if ctl.rate_hz is not None:
        return 1.0 / ctl.rate_hz
    if ctl.derivatives != "state" or ctl.velocity_noise_mps > 0:
        return scenario.dt_s
    return None


def _check_controller(scenario: Scenario) -> None:
    """A sampled controller ticks at whole steps and at every output row (and at every scan)."""
    rate = scenario.controller.rate_hz
    if rate is None:
        return
    period, dt = 1.0 / rate, scenario.dt_s
    sub = steps_ratio(period, dt)
    if sub is None or steps_ratio(scenario.output_dt_s, sub * dt) is None:
        raise ScenarioCheckError(
            "controller.rate_hz",
            f"{rate:g} Hz: its period {period:g} s must be a whole multiple of dt_s = {dt:g} s "
            f"and divide output_dt_s = {scenario.output_dt_s:g} s",
        )
    if scenario.sensing == "laser":
        scan_every = max(1, round(1.0 / (scenario.laser.rate_hz * dt)))
        if scan_every % sub:
            raise ScenarioCheckError(
                "controller.rate_hz",
                f"{rate:g} Hz does not divide the laser's scan period "
                f"({scan_every * dt:g} s): the scans are taken at ticks",
            )


def _check_navigation(scenario: Scenario) -> None:
    """The repulsion's influence distance must exceed its floor, or it turns into attraction."""
    nav = scenario.navigation
    if not nav.rho_max_m > nav.rho_floor_m:
        raise ScenarioCheckError(
            "navigation.rho_max_m",
            f"{nav.rho_max_m} m must exceed rho_floor_m = {nav.rho_floor_m} m (below it the "
            "repulsion would attract)",
        )


def _check_within_divergence(scenario: Scenario) -> None:
    """Start and goal must lie within ``limits.divergence_m`` of the origin: the run's
    divergence guard measures the distance from the origin (design §12)."""
    limit = scenario.limits.divergence_m
    for label, pose in (("start", scenario.start), ("goal", scenario.goal)):
        far = math.hypot(*pose.position_m)
        if not far < limit:
            raise ScenarioCheckError(
                f"{label}.position_m",
                f"lies {far:.6g} m from the origin, not within limits.divergence_m = {limit:g} m",
            )


def _check_places(scenario: Scenario, kinds: np.ndarray, data: np.ndarray) -> None:
    radius = scenario.navigation.radius_m
    distance = getattr(distance_to, "py_func", distance_to)
    for label, pose in (("start", scenario.start), ("goal", scenario.goal)):
        for i, obs in enumerate(scenario.obstacles):
            d = distance(kinds, data, i, *pose.position_m)[0]
            what = f"obstacle {i} ({describe(obs)})"
            if d <= 0:
                raise ScenarioCheckError(f"{label}.position_m", f"lies inside {what}")
            if label == "start" and d <= radius:
                raise ScenarioCheckError(
                    "start.position_m",
                    f"the vehicle's bounding sphere (navigation.radius_m = {radius} m) overlaps {what}",
                )


def check_scenario(scenario: Scenario) -> VehicleParams:
    """Every check beyond the schema; returns the scenario's vehicle (loaded once). Raises
    ScenarioCheckError naming the key."""
    vp = vehicle_params(scenario)
    _check_steps(scenario)
    _check_reference(scenario)
    _check_laser(scenario)
    _check_rotor_limits(scenario)
    _check_saturation(scenario, vp)
    _check_controller(scenario)
    _check_navigation(scenario)
    _check_within_divergence(scenario)
    kinds, data = obstacle_arrays(scenario)
    _check_places(scenario, kinds, data)
    return vp
