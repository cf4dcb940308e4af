"""Loading scenarios: built-in names or TOML paths, ``--set`` overrides, semantic checks."""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from quadfield.control.linear import coefficients_from_poles, is_hurwitz
from quadfield.errors import InputError
from quadfield.navigation.potential import FieldGains, closed_loop_polynomials
from quadfield.scenario import toml_writer
from quadfield.scenario.schema import Scenario, steps_ratio
from quadfield.vehicles.params import VehicleParams, check_params, load_preset
from quadfield.world.obstacles import describe, distance_to, world_arrays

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

FIGURES_GAINS = {"k_a": 5.0, "k_r": 8.0, "k_y": 5.0, "k_psi": 40.0}
"""The gain set that reproduces the report's plots (SPEC §5); the rest as the table."""
_DERIVED = {
    f"report-sim{i}-figures": (
        f"report-sim{i}",
        "the gain set that drew the report's plots (k_a 5, k_r 8, k_y 5, k_psi 40; SPEC §5)",
    )
    for i in (1, 2, 3)
}


def _builtin_folder() -> Any:
    return resources.files("quadfield.scenario") / "builtin"


def builtin_names() -> list[str]:
    """Names of the built-in scenarios."""
    files = [p.name[:-5] for p in _builtin_folder().iterdir() if p.name.endswith(".toml")]
    return sorted(files + list(_DERIVED))


def _builtin_raw(name: str) -> dict[str, Any]:
    if name in _DERIVED:
        base, what = _DERIVED[name]
        raw = _builtin_raw(base)
        raw["name"] = name
        raw["description"] = raw["description"].split(";")[0] + f"; {what}."
        raw["gains"] = {**raw.get("gains", {}), **FIGURES_GAINS}
        return raw
    file = _builtin_folder() / f"{name}.toml"
    if not file.is_file():
        raise InputError(
            f"scenario '{name}'",
            None,
            f"no such file and no built-in of that name; built-ins: {', '.join(builtin_names())}",
        )
    return tomllib.loads(file.read_text())


def read_raw(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    """The scenario as a plain dict and a label naming where it came from."""
    path = Path(name_or_path)
    if path.is_file():
        try:
            return tomllib.loads(path.read_text()), str(path)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(str(path), None, f"invalid TOML: {exc}") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(str(path), None, f"cannot read: {exc}") from None
    if path.suffix == ".toml" or "/" in str(name_or_path):
        raise InputError(str(path), None, "no such scenario file")
    return _builtin_raw(str(name_or_path)), f"built-in scenario '{name_or_path}'"


def parse_value(text: str) -> Any:
    """A ``--set`` value: any TOML value (``3``, ``[1, 2]``, ``"x"``, ``true``), else the string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_override(raw: dict[str, Any], assignment: str, where: str) -> None:
    """Apply one ``key=value`` (dotted key, integer parts index lists) to ``raw`` in place."""
    key, sep, text = assignment.partition("=")
    key = key.strip()
    if not sep or not key:
        raise InputError(where, None, f"--set '{assignment}' is not key=value")
    node: Any = raw
    parts = key.split(".")
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise InputError(
                    where, key, f"--set: '{part}' is not an index of a list of {len(node)}"
                )
            if last:
                node[int(part)] = parse_value(text.strip())
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = parse_value(text.strip())
            else:
                node = node.setdefault(part, {})
        else:
            raise InputError(where, key, f"--set: '{'.'.join(parts[:i])}' is not a table")


_UNION_TAGS = (
    "sphere",
    "cylinder",
    "box",
    "halfspace",
    "capsule",
    "hold",
    "line",
    "circle",
    "waypoints",
)

AUTHORS_LASER = {
    "pattern": "block",
    "horizontal_rays": 45,
    "vertical_rays": 90,
    "horizontal_fov_rad": 2 * math.pi,
    "vertical_fov_rad": math.pi,
    "min_range_m": 1.0,
    "max_range_m": 4.0,
    "rate_hz": 10.0,
    "noise_std_m": 0.005,
}
"""The report authors' Gazebo laser (SPEC §6): 45 x 90 rays over 2 pi x pi, 1-4 m, 10 Hz."""


def _validation_message(exc: ValidationError) -> tuple[str, str]:
    err = exc.errors()[0]
    raw_loc = list(err["loc"])
    # drop the discriminator tag pydantic inserts after a list index or the reference key
    loc = [
        str(p)
        for i, p in enumerate(raw_loc)
        if not (
            isinstance(p, str) and p.startswith("tuple[")
        )  # a union member: tuple[float, float]
        and not (
            p in _UNION_TAGS
            and i > 0
            and (isinstance(raw_loc[i - 1], int) or raw_loc[i - 1] == "reference")
        )
    ]
    msg = err["msg"]
    if err["type"] == "extra_forbidden":
        msg = "unknown key"
    elif "input" in err and err["type"] not in ("missing",):
        msg = f"{msg} (got {err['input']!r})"
    more = len(exc.errors()) - 1
    if more:
        msg += f" (and {more} more problem{'s' if more > 1 else ''})"
    return ".".join(loc), msg


def vehicle_params(scenario: Scenario, where: str) -> VehicleParams:
    """The scenario's vehicle: its preset with the scenario's overrides applied, checked."""
    try:
        preset = load_preset(scenario.vehicle.preset)
    except InputError as exc:
        detail = (
            exc.problem
            if exc.key in (None, "vehicle.preset")
            else f"key '{exc.key}': {exc.problem}"
        )
        raise InputError(
            where, "vehicle.preset", f"{scenario.vehicle.preset!r}: {detail}"
        ) from None
    overrides = {
        k: v for k, v in scenario.vehicle.model_dump(exclude={"preset"}).items() if v is not None
    }
    params = preset.params._replace(**overrides)
    check_params(params, physical=preset.physical, where=where)
    return params


def field_gains(scenario: Scenario) -> FieldGains:
    """The scenario's potential-field gains as the record the loop takes."""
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


def as_poles(poles: list[Any]) -> np.ndarray:
    """Scenario poles (numbers or [re, im]) as a complex array."""
    return np.array([complex(p[0], p[1]) if isinstance(p, tuple | list) else p for p in poles])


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


def _fastest_pole(scenario: Scenario, where: str) -> float:
    if scenario.guidance == "field":
        pos, yaw = closed_loop_polynomials(field_gains(scenario))
        for poly, name in ((pos, _POSITION_POLY), (yaw, _YAW_POLY)):
            if not is_hurwitz(poly[::-1][:-1]):
                raise InputError(where, "gains", _unstable_message(poly, name))
        roots = np.concatenate([np.roots(pos), np.roots(yaw)])
    else:
        if scenario.tracking is None:
            raise InputError(where, "tracking", "guidance = 'tracking' needs a [tracking] table")
        roots_list = []
        for key in ("poles_position", "poles_yaw"):
            poles = as_poles(getattr(scenario.tracking, key))
            try:
                coefficients_from_poles(poles)
            except ValueError as exc:
                raise InputError(where, f"tracking.{key}", str(exc)) from None
            roots_list.append(poles)
        roots = np.concatenate(roots_list)
    return float(np.max(np.abs(roots))) if roots.size else 0.0


def _check_reference_times(ref: Any, dt_s: float, where: str) -> None:
    """Reference durations and time gaps must span at least one integration step."""
    spans: list[tuple[str, float]] = []
    if ref.type == "line":
        spans = [("duration_s", ref.duration_s)]
    elif ref.type == "circle":
        spans = [("period_s", ref.period_s)]
    elif ref.type == "waypoints":
        spans = [("times_s", b - a) for a, b in zip(ref.times_s, ref.times_s[1:], strict=False)]
    for key, span in spans:
        if not span >= dt_s:
            raise InputError(
                where,
                f"tracking.reference.{key}",
                f"spans {span:.3g} s, less than one step (dt_s = {dt_s} s)"
                + ("; times must increase" if span <= 0 else ""),
            )


def check_scenario(scenario: Scenario, where: str) -> None:
    """Semantic checks beyond the schema; raise InputError naming the key."""
    vehicle_params(scenario, where)
    if scenario.dt_s > MAX_DT_S:
        raise InputError(where, "dt_s", f"{scenario.dt_s} s is too large: at most {MAX_DT_S} s")
    if scenario.dt_s < MIN_DT_S:
        raise InputError(where, "dt_s", f"{scenario.dt_s} s is too small: at least {MIN_DT_S} s")
    steps = scenario.duration_s / scenario.dt_s
    if steps > MAX_STEPS:
        raise InputError(
            where,
            "duration_s",
            f"{scenario.duration_s} s at dt_s = {scenario.dt_s} s is {steps:.3g} steps; at most {MAX_STEPS:.0e} per run",
        )
    rows = scenario.duration_s / scenario.output_dt_s
    if rows > MAX_ROWS:
        raise InputError(
            where,
            "output_dt_s",
            f"{scenario.duration_s} s stored every {scenario.output_dt_s} s is {rows:.3g} rows; "
            f"at most {MAX_ROWS:.0e}: raise output_dt_s",
        )
    fastest = _fastest_pole(scenario, where)
    if scenario.dt_s * fastest > MAX_DT_TIMES_POLE:
        raise InputError(
            where,
            "dt_s",
            f"{scenario.dt_s} s is too large for the closed loop's fastest pole "
            f"({fastest:.3g} rad/s): need dt_s <= {MAX_DT_TIMES_POLE / fastest:.3g} s",
        )
    if steps_ratio(scenario.output_dt_s, scenario.dt_s) is None:
        raise InputError(
            where,
            "output_dt_s",
            f"{scenario.output_dt_s} s is not a whole multiple of dt_s = {scenario.dt_s} s",
        )
    if steps_ratio(scenario.duration_s, scenario.output_dt_s) is None:
        raise InputError(
            where,
            "duration_s",
            f"{scenario.duration_s} s is not a whole multiple of output_dt_s = {scenario.output_dt_s} s",
        )
    if scenario.guidance == "tracking" and scenario.tracking is not None:
        from quadfield.sim.build import build_reference

        _check_reference_times(scenario.tracking.reference, scenario.dt_s, where)
        try:
            build_reference(scenario.tracking.reference)
        except ValueError as exc:
            raise InputError(where, "tracking.reference", str(exc)) from None
    _check_laser(scenario, where)
    try:
        kinds, data = world_arrays(scenario.obstacles)
    except ValueError as exc:
        index = str(exc).split(":")[0].split()[-1]
        raise InputError(where, f"obstacles.{index}", str(exc).split(": ", 1)[1]) from None
    radius = scenario.navigation.radius_m
    for label, pose in (("start", scenario.start), ("goal", scenario.goal)):
        for i, obs in enumerate(scenario.obstacles):
            d = getattr(distance_to, "py_func", distance_to)(kinds, data, i, *pose.position_m)[0]
            what = f"obstacle {i} ({describe(obs)})"
            if d <= 0:
                raise InputError(where, f"{label}.position_m", f"lies inside {what}")
            if label == "start" and d <= radius:
                raise InputError(
                    where,
                    "start.position_m",
                    f"the vehicle's bounding sphere (navigation.radius_m = {radius} m) overlaps {what}",
                )


def _check_laser(scenario: Scenario, where: str) -> None:
    """The scanner settings must be possible (only checked when the laser is used)."""
    if scenario.sensing != "laser":
        return
    las = scenario.laser
    if scenario.guidance == "tracking":
        raise InputError(
            where,
            "sensing",
            "laser sensing feeds the potential field; tracking guidance does not use it",
        )
    if not las.min_range_m < las.max_range_m:
        raise InputError(
            where,
            "laser.min_range_m",
            f"{las.min_range_m} m must be below max_range_m = {las.max_range_m} m",
        )
    if las.rate_hz * scenario.dt_s > 1.0 + 1e-9:
        raise InputError(
            where,
            "laser.rate_hz",
            f"{las.rate_hz} Hz is faster than the integration step allows (at most {1 / scenario.dt_s:g} Hz)",
        )
    if las.pattern == "ring" and las.vertical_rays != 1:
        raise InputError(
            where, "laser.vertical_rays", 'a ring scan has one vertical ray; use pattern = "block"'
        )
    if las.horizontal_rays * (las.vertical_rays if las.pattern == "block" else 1) > 1_000_000:
        raise InputError(where, "laser.horizontal_rays", "more than 1e6 rays per scan")


def load_scenario(
    name_or_path: str | Path, overrides: list[str] | tuple[str, ...] = ()
) -> Scenario:
    """Load a scenario by built-in name or TOML path, apply ``key=value`` overrides, validate.

    Raises InputError with one message naming the file, the key and the problem.
    """
    raw, where = read_raw(name_or_path)
    raw = copy.deepcopy(raw)
    for assignment in overrides:
        apply_override(raw, assignment, where)
    return scenario_from_dict(raw, where)


def scenario_from_dict(raw: dict[str, Any], where: str) -> Scenario:
    """Validate a scenario given as a plain dict (as read from TOML); ``where`` names it in
    errors. Raises InputError like ``load_scenario``."""
    raw = dict(raw)
    laser = raw.get("laser")
    if isinstance(laser, dict) and laser.get("preset") == "authors":
        raw["laser"] = {**AUTHORS_LASER, **laser}
    try:
        scenario = Scenario.model_validate(raw)
    except ValidationError as exc:
        key, msg = _validation_message(exc)
        raise InputError(where, key or None, msg) from None
    check_scenario(scenario, where)
    return scenario


def scenario_to_toml(scenario: Scenario) -> str:
    """The full scenario (defaults filled in) as TOML text that ``load_scenario`` accepts."""
    data = scenario.model_dump(mode="json", exclude_none=True)
    if not data.get("obstacles"):
        data.pop("obstacles", None)
    return toml_writer.dumps(data)
