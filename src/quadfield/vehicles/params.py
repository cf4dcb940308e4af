"""Vehicle parameter records and preset files (design §2, §7).

A preset file is TOML: the ``VehicleParams`` fields (SI numbers; all required but the rotor speed
range and the motor time constant, ``OPTIONAL_FIELDS``) and the
optional ``name``, ``source``, ``notes`` (strings), ``physical`` (bool), ``guessed`` (names of
parameters that are estimates) and the published torque limits ``max_torque_roll_pitch_N_m`` and
``max_torque_yaw_N_m`` (N m, metadata only: the model never reads them). ``PresetFile`` validates
it as the scenario schema validates a scenario: unknown keys are errors, numbers are numbers
(never strings or booleans), NaN and inf are refused, and each parameter has its sign
(``POSITIVE_FIELDS`` > 0, the rotor speed sum any sign, the rest >= 0). ``check_params`` then
adds the consistency checks of the rotor range and, for physical presets, the physical checks
(design §7.1).
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, NamedTuple

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, create_model
from pydantic_core import PydanticCustomError

from quadfield.errors import MAX_NESTING, InputError, brief, check_nesting, path_exists, read_text


class VehicleParams(NamedTuple):
    """Parameters of the quadrotor model, report eq. (4). Immutable; passes into numba kernels.

    Every field is SI. Drag coefficients are dimensionless aerodynamic coefficients folded with
    their reference areas (m^2 for translation, m^5 for rotation), as in eq. (4).
    """

    mass_kg: float
    """Total mass m (kg)."""
    gravity_m_per_s2: float
    """Gravitational acceleration g (m/s^2)."""
    inertia_x_kg_m2: float
    """Principal moment of inertia Ix about body x (kg m^2)."""
    inertia_y_kg_m2: float
    """Principal moment of inertia Iy about body y (kg m^2)."""
    inertia_z_kg_m2: float
    """Principal moment of inertia Iz about body z (kg m^2)."""
    rotor_inertia_kg_m2: float
    """Rotor inertia Ir for the gyroscopic terms (kg m^2)."""
    arm_length_m: float
    """Arm length l: roll/pitch torque = l * U2, l * U3 (m)."""
    yaw_moment_coeff_m: float
    """Coefficient of U4 in the yaw torque: tau_z = coeff * U4 (m). The report's d (E2)."""
    thrust_coeff_N_s2_per_rad2: float
    """Rotor thrust coefficient b: F_i = b Omega_i^2 (N s^2/rad^2)."""
    rotor_speed_sum_rad_s: float
    """Signed sum of rotor speeds Omega_m in the gyroscopic terms (rad/s), E13."""
    air_density_kg_per_m3: float
    """Air density rho_air (kg/m^3)."""
    drag_x: float
    """Translational drag coefficient Cx (m^2)."""
    drag_y: float
    """Translational drag coefficient Cy (m^2)."""
    drag_z: float
    """Translational drag coefficient Cz (m^2)."""
    drag_p: float
    """Rotational drag coefficient Cp (m^5)."""
    drag_q: float
    """Rotational drag coefficient Cq (m^5)."""
    drag_r: float
    """Rotational drag coefficient Cr (m^5)."""
    max_rotor_force_N: float
    """Largest force one rotor can give (N); 0 means unlimited."""
    min_rotor_speed_rad_s: float = 0.0
    """Lowest rotor speed the motors hold (rad/s) (idle); 0 with no rotor speed limits."""
    max_rotor_speed_rad_s: float = 0.0
    """Highest rotor speed (rad/s); 0 means unlimited (no rotor-level limits)."""
    motor_time_constant_s: float = 0.0
    """First-order time constant of a rotor's speed response (s); 0: instantaneous."""


FIELDS: tuple[str, ...] = VehicleParams._fields
UNITS: dict[str, str] = {
    "mass_kg": "kg",
    "gravity_m_per_s2": "m/s^2",
    "inertia_x_kg_m2": "kg m^2",
    "inertia_y_kg_m2": "kg m^2",
    "inertia_z_kg_m2": "kg m^2",
    "rotor_inertia_kg_m2": "kg m^2",
    "arm_length_m": "m",
    "yaw_moment_coeff_m": "m",
    "thrust_coeff_N_s2_per_rad2": "N s^2/rad^2",
    "rotor_speed_sum_rad_s": "rad/s",
    "air_density_kg_per_m3": "kg/m^3",
    "drag_x": "m^2",
    "drag_y": "m^2",
    "drag_z": "m^2",
    "drag_p": "m^5",
    "drag_q": "m^5",
    "drag_r": "m^5",
    "max_rotor_force_N": "N",
    "min_rotor_speed_rad_s": "rad/s",
    "max_rotor_speed_rad_s": "rad/s",
    "motor_time_constant_s": "s",
}
"""The unit of every ``VehicleParams`` field, as printed by ``quadfield preset``."""
OPTIONAL_FIELDS: dict[str, float] = dict(VehicleParams._field_defaults)
"""Parameters a preset file may leave out, with their defaults (the rotor speed range and the
motor time constant: absent, the vehicle has no rotor-level limits)."""
POSITIVE_FIELDS = (
    "mass_kg",
    "gravity_m_per_s2",
    "inertia_x_kg_m2",
    "inertia_y_kg_m2",
    "inertia_z_kg_m2",
    "arm_length_m",
    "yaw_moment_coeff_m",
    "thrust_coeff_N_s2_per_rad2",
)
"""Parameters that must be > 0."""
SIGNED_FIELDS = ("rotor_speed_sum_rad_s",)
"""Parameters of any sign; every other one must be >= 0."""


MAX_PRESET_BYTES = 2**20
"""Largest vehicle preset file read (bytes)."""


class _Strict(BaseModel):
    """Unknown keys, NaN and inf are errors; the model is read-only."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


MAX_PARAMETER = 1e6
"""Largest absolute value of any vehicle parameter (SI units)."""
MIN_POSITIVE_PARAMETER = 1e-12
"""Smallest value of a ``POSITIVE_FIELDS`` parameter (SI units): the model divides by masses,
inertias, arm lengths and coefficients, and 1 / 1e-12 times any other parameter stays far
below float64's range."""


def _not_tiny(value: float) -> float:
    if value < MIN_POSITIVE_PARAMETER:
        raise PydanticCustomError(
            "too_small",
            "must be >= {low}, got {value}",
            {"low": f"{MIN_POSITIVE_PARAMETER:g}", "value": brief(value)},
        )
    return value


def number_type(name: str) -> Any:
    """The strict, bounded number type (int or float, never a string or bool) of parameter
    ``name``: ``POSITIVE_FIELDS`` in [MIN_POSITIVE_PARAMETER, MAX_PARAMETER], the rotor speed
    sum in [-MAX_PARAMETER, MAX_PARAMETER], the rest in [0, MAX_PARAMETER] (SI units)."""
    if name in POSITIVE_FIELDS:
        return Annotated[
            float, Field(strict=True, gt=0, le=MAX_PARAMETER), AfterValidator(_not_tiny)
        ]
    if name in SIGNED_FIELDS:
        return Annotated[float, Field(strict=True, ge=-MAX_PARAMETER, le=MAX_PARAMETER)]
    return Annotated[float, Field(strict=True, ge=0, le=MAX_PARAMETER)]


ParamsModel = create_model(  # type: ignore[call-overload]
    "ParamsModel",
    __doc__="The VehicleParams fields, each a finite SI number with its sign.",
    __base__=_Strict,
    **{name: (number_type(name), OPTIONAL_FIELDS.get(name, ...)) for name in FIELDS},
)


def _known_parameter(name: str) -> str:
    if name not in FIELDS:
        raise PydanticCustomError("unknown_parameter", "not a vehicle parameter")
    return name


_Torque = Annotated[float, Field(strict=True, gt=0, le=MAX_PARAMETER)]
"""A published torque limit: a finite number in (0, MAX_PARAMETER] (N m)."""

FORCE_CONSISTENCY_RTOL = 1e-6
"""Largest relative difference allowed between ``max_rotor_force_N`` and b * max_speed^2."""


class PresetFile(ParamsModel):  # type: ignore[misc,valid-type]
    """A vehicle preset file: every ``VehicleParams`` field plus where the values come from."""

    name: Annotated[str, Field(strict=True)] | None = None
    """Preset name; the file name without ``.toml`` when absent."""
    source: Annotated[str, Field(strict=True)] = ""
    """Where the values come from (a paper, a data sheet)."""
    notes: Annotated[str, Field(strict=True)] = ""
    """Free text: known oddities of the values."""
    physical: Annotated[bool, Field(strict=True)] = True
    """Whether the values describe a real airframe (enables the physical checks)."""
    guessed: list[Annotated[str, Field(strict=True), AfterValidator(_known_parameter)]] = Field(
        default_factory=list
    )
    """Names of the parameters that are estimates, not taken from the source."""
    max_torque_roll_pitch_N_m: _Torque | None = None
    """Published roll/pitch torque limit (N m), metadata checked against the rotor range."""
    max_torque_yaw_N_m: _Torque | None = None
    """Published yaw torque limit (N m), metadata checked against the rotor range."""


def _problem(err: Any) -> str:
    """One pydantic error as this module has always worded it."""
    kind, value = err["type"], err.get("input")
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "missing"
    if kind == "finite_number":
        return f"must be a finite number, got {brief(value)}"
    if kind == "greater_than":
        return f"must be > {err['ctx']['gt']:g}, got {brief(value)}"
    if kind == "greater_than_equal":
        return f"must be >= {err['ctx']['ge']:g}, got {brief(value)}"
    if kind == "less_than_equal":
        return f"must be <= {err['ctx']['le']:g}, got {brief(value)}"
    if kind in ("float_type", "float_parsing"):
        return f"must be a number, got {brief(value)}"
    return f"{err['msg']} (got {brief(value)})"


def _input_error(exc: ValidationError, where: str) -> InputError:
    """The first problem of ``exc`` as an InputError on key ``vehicle.KEY``."""
    err = exc.errors(include_url=False)[0]
    key = ".".join(["vehicle", *(str(part) for part in err["loc"])])
    return InputError(where, key, _problem(err))


@dataclass(frozen=True)
class VehiclePreset:
    """A vehicle preset file: parameters plus where they come from."""

    name: str
    source: str
    notes: str
    physical: bool
    guessed: tuple[str, ...]
    params: VehicleParams
    max_torque_roll_pitch_N_m: float | None = None
    """Published roll/pitch torque limit (N m), if the source gives one."""
    max_torque_yaw_N_m: float | None = None
    """Published yaw torque limit (N m), if the source gives one."""


def preset_names() -> list[str]:
    """Names of the vehicle presets shipped with quadfield."""
    return list(_shipped_names())


@functools.cache
def _shipped_names() -> tuple[str, ...]:
    folder = resources.files("quadfield.vehicles") / "presets"
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


def rotor_force_range_N(params: VehicleParams) -> tuple[float, float]:
    """The force range of one rotor, (F_min, F_max) in N: F_min = b * min_speed^2 (0 without a
    speed range), F_max = ``max_rotor_force_N`` (inf when 0, unlimited)."""
    b = params.thrust_coeff_N_s2_per_rad2
    f_min = b * params.min_rotor_speed_rad_s**2
    f_max = params.max_rotor_force_N if params.max_rotor_force_N > 0 else math.inf
    return f_min, f_max


def check_params(
    params: VehicleParams,
    *,
    physical: bool,
    where: str,
    max_torque_roll_pitch_N_m: float | None = None,
    max_torque_yaw_N_m: float | None = None,
) -> None:
    """Check a parameter record; raise InputError naming ``where`` and the key (design §7.1).

    Always (``ParamsModel``): every value a finite number, the ``POSITIVE_FIELDS`` > 0, the rest
    >= 0 (the rotor speed sum may have any sign). With a rotor speed range (max speed > 0), for
    every preset: min speed < max speed, and ``max_rotor_force_N`` = b * max_speed^2 (relative
    ``FORCE_CONSISTENCY_RTOL``), the force the rotor-level simulation will use. For ``physical``
    presets also: thrust/weight 4 F_max / (m g) > 1 when rotors are limited; the hover force
    m g / 4 above the idle force b * min_speed^2; the radius of gyration sqrt(I / m) of each
    axis below the arm length; and published torque limits (N m, preset metadata) no larger
    than the rotors allow, l (F_max - F_min) for roll/pitch and kappa * 2 (F_max - F_min) for
    yaw.
    """
    values = {k: v.item() if isinstance(v, np.generic) else v for k, v in params._asdict().items()}
    try:
        ParamsModel.model_validate(values)
    except ValidationError as exc:
        raise _input_error(exc, where) from None
    params = VehicleParams(**{k: float(v) for k, v in values.items()})
    b = params.thrust_coeff_N_s2_per_rad2
    min_speed, max_speed = params.min_rotor_speed_rad_s, params.max_rotor_speed_rad_s
    if max_speed > 0:
        if min_speed >= max_speed:
            raise InputError(
                where,
                "vehicle.min_rotor_speed_rad_s",
                f"min rotor speed {min_speed:g} rad/s is not below the max rotor speed "
                f"{max_speed:g} rad/s",
            )
        expected_N = b * max_speed**2
        if abs(params.max_rotor_force_N - expected_N) > FORCE_CONSISTENCY_RTOL * expected_N:
            raise InputError(
                where,
                "vehicle.max_rotor_force_N",
                f"{params.max_rotor_force_N:.7g} N is not b * max_rotor_speed^2 = "
                f"{expected_N:.7g} N (relative difference above {FORCE_CONSISTENCY_RTOL:g}): "
                f"inconsistent rotor range",
            )
    if not physical:
        return
    weight_N = params.mass_kg * params.gravity_m_per_s2
    if params.max_rotor_force_N > 0 and 4 * params.max_rotor_force_N <= weight_N:
        raise InputError(
            where,
            "vehicle.max_rotor_force_N",
            f"thrust/weight = {4 * params.max_rotor_force_N / weight_N:.2f} <= 1: cannot hover",
        )
    f_min, f_max = rotor_force_range_N(params)
    if f_min >= weight_N / 4:
        raise InputError(
            where,
            "vehicle.min_rotor_speed_rad_s",
            f"hover force m g / 4 = {weight_N / 4:.4g} N is not above the idle force "
            f"b * min_speed^2 = {f_min:.4g} N: cannot hover",
        )
    for axis in ("x", "y", "z"):
        inertia = getattr(params, f"inertia_{axis}_kg_m2")
        gyration_m = math.sqrt(inertia / params.mass_kg)
        if gyration_m >= params.arm_length_m:
            raise InputError(
                where,
                f"vehicle.inertia_{axis}_kg_m2",
                f"radius of gyration {gyration_m:.3f} m is not below the arm length "
                f"{params.arm_length_m} m: implausible for a physical airframe",
            )
    span_N = f_max - f_min
    limits = [
        (
            "max_torque_roll_pitch_N_m",
            max_torque_roll_pitch_N_m,
            params.arm_length_m * span_N,
            "l * (F_max - F_min)",
        ),
        (
            "max_torque_yaw_N_m",
            max_torque_yaw_N_m,
            params.yaw_moment_coeff_m * 2 * span_N,
            "kappa * 2 * (F_max - F_min)",
        ),
    ]
    for key, published, possible, formula in limits:
        if published is not None and published > possible:
            raise InputError(
                where,
                f"vehicle.{key}",
                f"published torque limit {published:.4g} N m is larger than the rotors allow, "
                f"{formula} = {possible:.4g} N m",
            )


def load_preset(name_or_path: str | Path) -> VehiclePreset:
    """Load a vehicle preset (SI units) by shipped name (e.g. ``"report"``) or from a TOML path.

    The file is validated by ``PresetFile``, then by ``check_params``; any problem raises one
    InputError naming the file (or the preset) and the key (``vehicle.mass_kg``)."""
    if not isinstance(name_or_path, str | Path):
        raise InputError(
            "vehicle preset",
            "vehicle.preset",
            f"expected a name or a path, got {type(name_or_path).__name__}",
        )
    path = Path(name_or_path)
    if path.suffix == ".toml" or path_exists(path):
        where = str(path)
        text = read_text(path, where, what="vehicle file", max_bytes=MAX_PRESET_BYTES)
    else:
        where = f"vehicle preset '{name_or_path}'"
        if str(name_or_path) not in preset_names():
            raise InputError(
                where, "vehicle.preset", f"unknown preset; available: {', '.join(preset_names())}"
            )
        return _shipped_preset(str(name_or_path))
    return _parse_preset(text, where, path.stem)


@functools.cache
def _shipped_preset(name: str) -> VehiclePreset:
    """A shipped preset, read and checked once per process (a sweep builds thousands of
    scenarios on one preset; the record is immutable)."""
    folder = resources.files("quadfield.vehicles") / "presets"
    text = (folder / f"{name}.toml").read_text(encoding="utf-8")
    return _parse_preset(text, f"vehicle preset '{name}'", name)


def _parse_preset(text: str, where: str, stem: str) -> VehiclePreset:
    """The preset of TOML ``text`` (SI units), validated; InputError naming ``where``."""
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise InputError(where, None, f"nested deeper than {MAX_NESTING} levels") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(where, None, f"invalid TOML: {exc}") from None
    except ValueError as exc:  # an integer of more than 4300 digits
        raise InputError(where, None, f"invalid TOML: {exc}") from None
    check_nesting(data, where)
    try:
        preset = PresetFile.model_validate(data)
    except ValidationError as exc:
        raise _input_error(exc, where) from None
    params = VehicleParams(**{k: float(getattr(preset, k)) for k in FIELDS})
    check_params(
        params,
        physical=preset.physical,
        where=where,
        max_torque_roll_pitch_N_m=preset.max_torque_roll_pitch_N_m,
        max_torque_yaw_N_m=preset.max_torque_yaw_N_m,
    )
    return VehiclePreset(
        name=stem if preset.name is None else preset.name,
        source=preset.source,
        notes=preset.notes.strip(),
        physical=preset.physical,
        guessed=tuple(preset.guessed),
        params=params,
        max_torque_roll_pitch_N_m=preset.max_torque_roll_pitch_N_m,
        max_torque_yaw_N_m=preset.max_torque_yaw_N_m,
    )
