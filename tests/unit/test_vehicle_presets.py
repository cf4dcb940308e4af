"""Vehicle preset files: validated like scenarios (strict numbers, unknown keys, NaN/inf), then
checked physically; every problem is one InputError naming the file and the key."""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from quadfield.errors import InputError
from quadfield.vehicles.params import (
    FIELDS,
    POSITIVE_FIELDS,
    VehicleParams,
    check_params,
    load_preset,
    preset_names,
)

REPORT_TEXT = (resources.files("quadfield.vehicles") / "presets" / "report.toml").read_text()
REPORT = tomllib.loads(REPORT_TEXT)

PHYSICAL = {
    **{k: v for k, v in REPORT.items() if k in FIELDS},
    "physical": True,
    "inertia_x_kg_m2": 4e-3,
    "inertia_y_kg_m2": 4e-3,
    "inertia_z_kg_m2": 8e-3,
    "max_rotor_force_N": 4.0,
}
"""A plausible airframe: the report's vehicle with realistic inertia and limited rotors."""


def toml_text(data: dict) -> str:
    lines = []
    for key, value in data.items():
        if isinstance(value, bool):
            lines.append(f"{key} = {'true' if value else 'false'}")
        elif isinstance(value, float) and math.isnan(value):
            lines.append(f"{key} = nan")
        elif isinstance(value, float) and math.isinf(value):
            lines.append(f"{key} = {'inf' if value > 0 else '-inf'}")
        elif isinstance(value, str | list | dict):
            lines.append(f"{key} = {toml_value(value)}")
        else:
            lines.append(f"{key} = {value!r}")
    return "\n".join(lines) + "\n"


def toml_value(value) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    return repr(value)


def write(tmp_path: Path, data: dict, name: str = "quad.toml") -> Path:
    path = tmp_path / name
    path.write_text(toml_text(data))
    return path


def load_error(path: Path) -> InputError:
    with pytest.raises(InputError) as info:
        load_preset(path)
    err = info.value
    assert err.where == str(path)
    assert "\n" not in err.message
    return err


# --- the shipped preset ----------------------------------------------------------------------


def test_the_report_preset_holds_the_file_values():
    preset = load_preset("report")
    assert preset_names() == ["authors", "report"]
    assert preset.params == VehicleParams(**{k: float(REPORT[k]) for k in FIELDS})
    assert all(type(v) is float for v in preset.params)
    assert preset.name == "report" and preset.physical is False
    assert preset.guessed == ("thrust_coeff_N_s2_per_rad2", "air_density_kg_per_m3")
    assert preset.notes == REPORT["notes"].strip() and preset.source == REPORT["source"]


def test_the_authors_preset_is_the_report_vehicle_with_the_simulator_inertia():
    """The report authors' Gazebo files differ from the table only in the inertia (design §6)."""
    authors, report = load_preset("authors"), load_preset("report")
    inertia = ("inertia_x_kg_m2", "inertia_y_kg_m2", "inertia_z_kg_m2")
    assert tuple(getattr(authors.params, k) for k in inertia) == (0.02, 0.02, 0.04)
    for k in FIELDS:
        if k not in inertia:
            assert getattr(authors.params, k) == getattr(report.params, k), k
    assert authors.name == "authors" and authors.physical is False


def test_a_preset_file_by_path_loads_and_takes_its_name_from_the_file(tmp_path):
    path = write(tmp_path, PHYSICAL, "my_quad.toml")
    assert tomllib.loads(path.read_text()) == PHYSICAL
    preset = load_preset(path)
    assert preset.name == "my_quad" and preset.physical is True
    assert preset.params.max_rotor_force_N == 4.0 and preset.guessed == ()
    assert load_preset(str(path)) == preset


def test_integers_are_numbers(tmp_path):
    preset = load_preset(write(tmp_path, {**PHYSICAL, "mass_kg": 1, "drag_x": 0}))
    assert preset.params.mass_kg == 1.0 and type(preset.params.mass_kg) is float


# --- malformed files -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "key", "words"),
    [
        ({"colour": "red"}, "vehicle.colour", ["unknown key"]),
        ({"extra": {"a": 1}}, "vehicle.extra", ["unknown key"]),
        ({"mass_kg": "0.64"}, "vehicle.mass_kg", ["must be a number", "'0.64'"]),
        ({"mass_kg": True}, "vehicle.mass_kg", ["must be a number", "True"]),
        ({"mass_kg": [0.64]}, "vehicle.mass_kg", ["must be a number"]),
        ({"mass_kg": {"value": 0.64}}, "vehicle.mass_kg", ["must be a number"]),
        ({"mass_kg": math.nan}, "vehicle.mass_kg", ["finite"]),
        ({"drag_x": math.inf}, "vehicle.drag_x", ["finite"]),
        ({"rotor_speed_sum_rad_s": -math.inf}, "vehicle.rotor_speed_sum_rad_s", ["finite"]),
        ({"mass_kg": -1.0}, "vehicle.mass_kg", ["must be > 0", "-1.0"]),
        ({"arm_length_m": 0.0}, "vehicle.arm_length_m", ["must be > 0"]),
        ({"drag_q": -0.1}, "vehicle.drag_q", ["must be >= 0", "-0.1"]),
        ({"max_rotor_force_N": -4.0}, "vehicle.max_rotor_force_N", ["must be >= 0"]),
        ({"physical": "yes"}, "vehicle.physical", ["boolean", "'yes'"]),
        ({"physical": 1}, "vehicle.physical", ["boolean"]),
        ({"name": 3}, "vehicle.name", ["string"]),
        ({"notes": ["a"]}, "vehicle.notes", ["string"]),
        ({"guessed": "mass_kg"}, "vehicle.guessed", ["list"]),
        ({"guessed": ["mass_kg", "wings"]}, "vehicle.guessed.1", ["not a vehicle parameter"]),
    ],
)
def test_malformed_file_names_the_key(tmp_path, changes, key, words):
    err = load_error(write(tmp_path, {**PHYSICAL, **changes}))
    assert err.key == key, err.message
    for word in words:
        assert word in err.problem, err.message


@pytest.mark.parametrize("field", FIELDS)
def test_every_parameter_is_required(tmp_path, field):
    data = {k: v for k, v in PHYSICAL.items() if k != field}
    err = load_error(write(tmp_path, data))
    assert (err.key, err.problem) == (f"vehicle.{field}", "missing")


@pytest.mark.parametrize("field", FIELDS)
def test_signs(tmp_path, field):
    if field == "rotor_speed_sum_rad_s":
        preset = load_preset(write(tmp_path, {**PHYSICAL, field: -300.0}))
        assert preset.params.rotor_speed_sum_rad_s == -300.0
        return
    zero_ok = field not in POSITIVE_FIELDS
    bad = -1e-9 if zero_ok else 0.0
    err = load_error(write(tmp_path, {**PHYSICAL, field: bad}))
    assert err.key == f"vehicle.{field}"
    assert err.problem == (f"must be >= 0, got {bad}" if zero_ok else f"must be > 0, got {bad}")


def test_invalid_toml_and_unknown_preset(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("mass_kg = = 1\n")
    assert load_error(path).problem.startswith("invalid TOML")
    with pytest.raises(InputError) as info:
        load_preset("no-such-quad")
    assert info.value.key == "vehicle.preset" and "available: authors, report" in info.value.problem
    with pytest.raises(InputError, match="cannot read vehicle file"):
        load_preset(tmp_path / "absent.toml")


# --- physical checks -------------------------------------------------------------------------


def test_physical_preset_must_be_able_to_hover(tmp_path):
    weight = PHYSICAL["mass_kg"] * PHYSICAL["gravity_m_per_s2"]  # 6.28 N
    err = load_error(write(tmp_path, {**PHYSICAL, "max_rotor_force_N": weight / 4}))
    assert err.key == "vehicle.max_rotor_force_N"
    assert "thrust/weight = 1.00 <= 1: cannot hover" in err.problem
    assert load_preset(write(tmp_path, {**PHYSICAL, "max_rotor_force_N": weight / 4 * 1.01}))
    assert load_preset(write(tmp_path, {**PHYSICAL, "max_rotor_force_N": 0.0}))  # unlimited


def test_physical_preset_needs_a_plausible_inertia(tmp_path):
    # radius of gyration sqrt(I / m) = sqrt(0.2 / 0.64) = 0.559 m > 0.165 m arm
    err = load_error(write(tmp_path, {**PHYSICAL, "inertia_y_kg_m2": 0.2}))
    assert err.key == "vehicle.inertia_y_kg_m2"
    assert "radius of gyration 0.559 m is not below the arm length 0.165 m" in err.problem
    assert load_preset(write(tmp_path, {**PHYSICAL, "inertia_y_kg_m2": 0.2, "physical": False}))


# --- check_params (the scenario's overrides) -------------------------------------------------


def test_check_params_words_the_problems_as_before():
    params = load_preset("report").params
    for change, key, problem in [
        ({"mass_kg": 0.0}, "vehicle.mass_kg", "must be > 0, got 0.0"),
        ({"drag_x": -0.1}, "vehicle.drag_x", "must be >= 0, got -0.1"),
        (
            {"inertia_z_kg_m2": math.nan},
            "vehicle.inertia_z_kg_m2",
            "must be a finite number, got nan",
        ),
    ]:
        with pytest.raises(InputError) as info:
            check_params(params._replace(**change), physical=False, where="here")
        assert (info.value.where, info.value.key, info.value.problem) == ("here", key, problem)
    check_params(params._replace(rotor_speed_sum_rad_s=-5.0), physical=False, where="here")


def test_check_params_takes_numpy_numbers():
    params = load_preset("report").params._replace(mass_kg=np.float32(0.5), drag_x=np.int64(0))
    check_params(params, physical=False, where="here")
    with pytest.raises(InputError, match="must be > 0"):
        check_params(params._replace(mass_kg=np.float32(-0.5)), physical=False, where="here")
