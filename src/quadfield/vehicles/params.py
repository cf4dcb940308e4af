"""Vehicle parameter records and preset files (SPEC §2, §7)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import NamedTuple

from quadfield.errors import InputError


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


FIELDS: tuple[str, ...] = VehicleParams._fields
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


@dataclass(frozen=True)
class VehiclePreset:
    """A vehicle preset file: parameters plus where they come from."""

    name: str
    source: str
    notes: str
    physical: bool
    guessed: tuple[str, ...]
    params: VehicleParams


def preset_names() -> list[str]:
    """Names of the vehicle presets shipped with quadfield."""
    folder = resources.files("quadfield.vehicles") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def check_params(params: VehicleParams, *, physical: bool, where: str) -> None:
    """Check a parameter record; raise InputError naming ``where`` and the key.

    Always: every value finite, the positive ones > 0, the rest >= 0 (rotor speed sum may have
    any sign). For ``physical`` presets also: thrust/weight > 1 when rotors are limited, and the
    radius of gyration of each axis below the arm length.
    """
    for key, value in params._asdict().items():
        if not math.isfinite(value):
            raise InputError(where, f"vehicle.{key}", f"must be a finite number, got {value}")
        if key in POSITIVE_FIELDS and value <= 0:
            raise InputError(where, f"vehicle.{key}", f"must be > 0, got {value}")
        if key != "rotor_speed_sum_rad_s" and value < 0:
            raise InputError(where, f"vehicle.{key}", f"must be >= 0, got {value}")
    if not physical:
        return
    weight_N = params.mass_kg * params.gravity_m_per_s2
    if params.max_rotor_force_N > 0 and 4 * params.max_rotor_force_N <= weight_N:
        raise InputError(
            where,
            "vehicle.max_rotor_force_N",
            f"thrust/weight = {4 * params.max_rotor_force_N / weight_N:.2f} <= 1: cannot hover",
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


def load_preset(name_or_path: str | Path) -> VehiclePreset:
    """Load a vehicle preset by shipped name (e.g. ``"report"``) or from a TOML file path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        where = str(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise InputError(where, None, f"cannot read vehicle file: {exc.strerror}") from None
    else:
        where = f"vehicle preset '{name_or_path}'"
        folder = resources.files("quadfield.vehicles") / "presets"
        file = folder / f"{name_or_path}.toml"
        if not file.is_file():
            raise InputError(
                where, "vehicle.preset", f"unknown preset; available: {', '.join(preset_names())}"
            )
        text = file.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(where, None, f"invalid TOML: {exc}") from None
    meta = {"name", "source", "notes", "physical", "guessed"}
    unknown = sorted(set(data) - meta - set(FIELDS))
    if unknown:
        raise InputError(where, f"vehicle.{unknown[0]}", "unknown key")
    missing = [f for f in FIELDS if f not in data]
    if missing:
        raise InputError(where, f"vehicle.{missing[0]}", "missing")
    for key in FIELDS:
        if not isinstance(data[key], int | float) or isinstance(data[key], bool):
            raise InputError(where, f"vehicle.{key}", f"must be a number, got {data[key]!r}")
    params = VehicleParams(**{k: float(data[k]) for k in FIELDS})
    physical = bool(data.get("physical", True))
    check_params(params, physical=physical, where=where)
    return VehiclePreset(
        name=str(data.get("name", path.stem)),
        source=str(data.get("source", "")),
        notes=str(data.get("notes", "")).strip(),
        physical=physical,
        guessed=tuple(data.get("guessed", ())),
        params=params,
    )
