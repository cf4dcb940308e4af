"""``--set key=value`` overrides, and ``show`` output that loads back to the same scenario.

Overrides: dotted keys walk tables, integer parts index lists, values are read as TOML values
and fall back to the bare string. Round trip: ``load_scenario(file written by show)`` equals
the scenario ``show`` printed, for every built-in and with overrides.
"""

from __future__ import annotations

import math
import tempfile
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import quadfield
from quadfield import InputError, Scenario
from quadfield.cli import app
from quadfield.scenario import toml_writer
from quadfield.scenario.checks import vehicle_params
from quadfield.scenario.loader import parse_value


def load(name: str = "report-sim1", *overrides: str) -> Scenario:
    return quadfield.load_scenario(name, list(overrides))


def override_error(*overrides: str, name: str = "report-sim1") -> InputError:
    with pytest.raises(InputError) as info:
        load(name, *overrides)
    assert "\n" not in info.value.message
    assert info.value.where == f"built-in scenario '{name}'"
    return info.value


# --- parse_value: TOML values, else the string ----------------------------------------------


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("3", 3),
        ("-2", -2),
        ("2.5", 2.5),
        ("1e-3", 1e-3),
        ("1_000", 1000),
        ("0x10", 16),
        ("[1, 2.5, -3]", [1, 2.5, -3]),
        ("[[1, 2], 3]", [[1, 2], 3]),
        ('"sum"', "sum"),
        ("'a b'", "a b"),
        ("true", True),
        ("false", False),
        ("{ a = 1, b = [2] }", {"a": 1, "b": [2]}),
        ("sum", "sum"),
        ("hello world", "hello world"),
        ("report-sim1", "report-sim1"),
        ("[1, 2", "[1, 2"),
        ("", ""),
        ("True", "True"),
    ],
)
def test_values_are_toml_else_strings(text, value):
    parsed = parse_value(text)
    assert parsed == value
    assert type(parsed) is type(value)


@pytest.mark.parametrize(
    ("text", "check"), [("nan", math.isnan), ("inf", math.isinf), ("-inf", math.isinf)]
)
def test_special_floats_are_parsed_as_floats(text, check):
    parsed = parse_value(text)
    assert isinstance(parsed, float)
    assert check(parsed)


# --- what an override changes ---------------------------------------------------------------


def test_dotted_key_sets_a_table_entry():
    base, sc = load(), load("report-sim1", "gains.k_a=5")
    assert sc.gains.k_a == 5.0
    assert sc.gains.model_copy(update={"k_a": base.gains.k_a}) == base.gains
    assert sc.model_copy(update={"gains": base.gains}) == base


def test_top_level_key():
    assert load("report-sim1", "duration_s=5").duration_s == 5.0


def test_vehicle_parameter_reaches_the_vehicle_record():
    sc = load("report-sim1", "vehicle.mass_kg=0.7")
    assert sc.vehicle.mass_kg == 0.7
    params = vehicle_params(sc)
    assert params.mass_kg == 0.7
    assert params.inertia_x_kg_m2 == vehicle_params(load()).inertia_x_kg_m2


def test_list_index_in_an_array_of_tables():
    sc = load("report-sim1", "obstacles.0.radius_m=1.5")
    assert sc.obstacles[0].radius_m == 1.5
    assert sc.obstacles[0].center_m == (3.0, 5.0)


def test_second_obstacle_and_a_vector_entry():
    sc = load("report-sim3", "obstacles.1.center_m.0=12.5")
    assert sc.obstacles[1].center_m == (12.5, 13.0)
    assert sc.obstacles[0] == load("report-sim3").obstacles[0]


def test_index_into_a_vector():
    assert load("report-sim1", "start.position_m.1=0.5").start.position_m == (0.0, 0.5, 7.0)


def test_array_value_replaces_the_vector():
    assert load("report-sim1", "start.position_m=[1, 0, 7]").start.position_m == (1.0, 0.0, 7.0)


def test_quoted_and_bare_strings():
    assert load("report-sim1", 'navigation.repulsion="sum"').navigation.repulsion == "sum"
    assert load("report-sim1", "navigation.repulsion=sum").navigation.repulsion == "sum"
    assert load("report-sim1", "name=my-run").name == "my-run"
    assert load("report-sim1", "description=a=b c").description == "a=b c"


def test_whitespace_around_key_and_value_is_ignored():
    assert load("report-sim1", "  gains.k_r =  8 ").gains.k_r == 8.0


def test_later_overrides_win():
    assert load("report-sim1", "gains.k_a=4", "gains.k_a=4.5").gains.k_a == 4.5


def test_new_table_from_dotted_keys():
    sc = load(
        "report-sim1",
        "guidance=tracking",
        "tracking.reference.type=hold",
        "tracking.reference.position_m=[1, 1, 7]",
        "tracking.poles_yaw=[[-2, 1], [-2, -1]]",
    )
    assert sc.guidance == "tracking"
    assert sc.tracking.reference.position_m == (1.0, 1.0, 7.0)
    assert sc.tracking.poles_yaw == ((-2.0, 1.0), (-2.0, -1.0))  # a tuple: immutable


def test_inline_table_value():
    sc = load("report-sim1", "tolerances={ goal_m = 0.2 }")
    assert sc.tolerances.goal_m == 0.2
    assert sc.tolerances.goal_yaw_rad == load().tolerances.goal_yaw_rad


def test_overrides_do_not_leak_into_the_builtin():
    before = load()
    load("report-sim1", "gains.k_a=5", "obstacles.0.radius_m=2")
    assert load() == before
    assert load().obstacles[0].radius_m == 1.0


# --- overrides that must be refused ----------------------------------------------------------


def test_bool_for_a_number_is_refused():
    err = override_error("dt_s=true")
    assert err.key == "dt_s"
    assert "True" in err.problem


def test_number_for_a_string_is_refused():
    # the value is read as TOML, so 3 is a number: a name that is all digits needs quotes
    err = override_error("name=3")
    assert err.key == "name"
    assert load("report-sim1", 'name="3"').name == "3"


def test_empty_value_is_an_empty_string():
    err = override_error("gains.k_a=")
    assert err.key == "gains.k_a"
    assert "''" in err.problem


@pytest.mark.parametrize(
    ("assignment", "key"),
    [
        ("bogus=1", "bogus"),
        ("gains.k_z=1", "gains.k_z"),
        ("obstacles.0.height_m=3", "obstacles.0.height_m"),
        ("vehicle.colour=red", "vehicle.colour"),
        ("foo.bar=1", "foo"),
    ],
)
def test_unknown_key_is_named(assignment, key):
    err = override_error(assignment)
    assert err.key == key
    assert err.problem == "unknown key"


@pytest.mark.parametrize(
    ("assignment", "key", "part"),
    [
        ("obstacles.1.radius_m=1", "obstacles.1.radius_m", "'1'"),
        ("obstacles.x.radius_m=1", "obstacles.x.radius_m", "'x'"),
        ("obstacles.-1.radius_m=1", "obstacles.-1.radius_m", "'-1'"),
        ("start.position_m.3=1", "start.position_m.3", "'3'"),
        ("start.position_m.a=1", "start.position_m.a", "'a'"),
    ],
)
def test_bad_list_index_is_named(assignment, key, part):
    err = override_error(assignment)
    assert err.key == key
    assert part in err.problem
    assert "index" in err.problem


def test_bad_index_names_the_list_length():
    assert "list of 2" in override_error("obstacles.2.radius_m=1", name="report-sim3").problem


@pytest.mark.parametrize(
    ("name", "assignment", "key", "problem"),
    [
        ("report-sim1", "name.x=1", "name.x", "'name' is not a table"),
        # k_a is set in the -figures built-in: dotting into it is refused by the override
        ("report-sim1-figures", "gains.k_a.x=1", "gains.k_a.x", "'gains.k_a' is not a table"),
        # report-sim1 leaves k_a to its default: the table {x = 1} is refused by the schema
        ("report-sim1", "gains.k_a.x=1", "gains.k_a", "valid number"),
    ],
)
def test_dotting_into_a_value_is_refused(name, assignment, key, problem):
    err = override_error(assignment, name=name)
    assert err.key == key
    assert problem in err.problem


@pytest.mark.parametrize("assignment", ["noequals", "=5", " = 5", ""])
def test_not_key_value(assignment):
    err = override_error(assignment)
    assert err.key is None
    assert f"'{assignment}'" in err.problem
    assert "key=value" in err.problem


def test_override_that_breaks_a_semantic_rule_is_named():
    err = override_error("obstacles.0.center_m=[0, 0]")
    assert err.key == "start.position_m"
    assert "inside" in err.problem


# --- show round trips -------------------------------------------------------------------------

runner = CliRunner()


def show(name: str, *overrides: str) -> str:
    args = ["show", name]
    for assignment in overrides:
        args += ["--set", assignment]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    return result.stdout


def round_trip(folder: Path, name: str, *overrides: str) -> tuple[Scenario, Scenario, str]:
    text = show(name, *overrides)
    path = folder / "shown.toml"
    path.write_text(text, encoding="utf-8")
    return load(name, *overrides), quadfield.load_scenario(path), text


@pytest.mark.parametrize("name", quadfield.builtin_names())
def test_show_round_trips_every_builtin(tmp_path, name):
    original, again, text = round_trip(tmp_path, name)
    assert again == original
    assert quadfield.scenario_to_toml(again) == text


def test_show_prints_every_table_with_defaults():
    data = tomllib.loads(show("report-sim1"))
    for table in ("vehicle", "start", "goal", "gains", "navigation", "tolerances", "limits"):
        assert isinstance(data[table], dict), table
    assert set(data["gains"]) == set(
        quadfield.Scenario.model_fields["gains"].annotation.model_fields
    )


SHOW_OVERRIDES = [
    ("report-sim1", ["gains.k_a=4.5", "obstacles.0.radius_m=1.25", "navigation.repulsion=sum"]),
    ("report-sim3", ["obstacles.1.center_m=[12.0, 13.5]", "start.yaw_rad=0.1", "dt_s=0.0005"]),
    ("report-sim2-figures", ["vehicle.mass_kg=0.7", "vehicle.drag_x=0.1", "duration_s=5"]),
    ("report-sim1", ["obstacles=[]"]),
    ("report-sim1", ["obstacles.0={ type = 'sphere', center_m = [3, 5, 7], radius_m = 1 }"]),
    ("report-sim1", ['name="quoted \\"name\\" and\\ttab"', "description='ünïcødé → ψ'"]),
    (
        "report-sim1",
        [
            "guidance=tracking",
            "tracking.reference={ type = 'circle', center_m = [0, 0, 7], radius_m = 2, period_s = 20 }",
            "tracking.poles_position=[[-1, 2], [-1, -2], -3, -4]",
        ],
    ),
]


@pytest.mark.parametrize(("name", "overrides"), SHOW_OVERRIDES)
def test_show_round_trips_with_overrides(tmp_path, name, overrides):
    original, again, text = round_trip(tmp_path, name, *overrides)
    assert again == original
    assert again != load(name)
    assert quadfield.scenario_to_toml(again) == text


def test_show_output_of_a_file_round_trips_again(tmp_path):
    first = tmp_path / "first.toml"
    first.write_text(show("report-sim3", "gains.k_r=7"))
    second = tmp_path / "second.toml"
    second.write_text(show(str(first)))
    assert second.read_text() == first.read_text()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    k_a=st.floats(0.05, 10.0),
    radius=st.floats(0.01, 2.0),
    yaw=st.floats(-10.0, 10.0),
    name=st.text(st.characters(exclude_categories=("Cs",), exclude_characters="\x7f"), max_size=20),
)
def test_round_trip_is_exact_for_arbitrary_floats_and_text(k_a, radius, yaw, name):
    overrides = [f"gains.k_a={k_a!r}", f"obstacles.0.radius_m={radius!r}", f"goal.yaw_rad={yaw!r}"]
    overrides.append("name=" + toml_writer._value(name))
    try:
        original = load("report-sim1", *overrides)
    except InputError:  # e.g. a radius that puts the goal inside the cylinder is refused
        return
    assert original.gains.k_a == k_a
    assert original.name == name
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "s.toml"
        path.write_text(quadfield.scenario_to_toml(original), encoding="utf-8")
        assert quadfield.load_scenario(path) == original


def test_show_round_trips_a_del_character(tmp_path):
    original, again, _ = round_trip(tmp_path, "report-sim1", 'description="a\\u007fb"')
    assert original.description == "a\x7fb"
    assert again == original


def test_toml_writer_round_trips_any_key():
    data = {"\U00010000": 1, "clé": {"ψ": 2.0}}
    assert tomllib.loads(toml_writer.dumps(data)) == data
