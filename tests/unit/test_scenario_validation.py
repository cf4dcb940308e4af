"""Scenario validation: every malformed scenario gives one InputError naming the file and key.

Explicit cases cover each rule of the schema and of the semantic checks (design §13); a
property-based part mutates a valid scenario into arbitrary broken files and checks that
loading either succeeds or raises InputError, never anything else, on the library path and
through the ``quadfield run`` command.
"""

from __future__ import annotations

import copy
import math
import os
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import quadfield
from quadfield import InputError, Scenario
from quadfield.scenario import toml_writer

DELETE = object()
"""Marker for ``with_changes``: remove the key."""

BASE_SIM1 = tomllib.loads(quadfield.scenario_to_toml(quadfield.load_scenario("report-sim1")))
"""The complete report-sim1 scenario (every default filled in), as ``quadfield show`` prints it."""
BASE_SIM3 = tomllib.loads(quadfield.scenario_to_toml(quadfield.load_scenario("report-sim3")))
TRACKING = {
    "reference": {
        "type": "waypoints",
        "points": [[0.0, 0.0, 7.0, 0.0], [2.0, 1.0, 7.5, 0.3], [4.0, 0.0, 7.0, 0.0]],
        "times_s": [0.0, 5.0, 10.0],
    },
    "poles_position": [[-1.0, 1.0], [-1.0, -1.0], -2.0, -3.0],
    "poles_yaw": [-2.0, -3.0],
}
BASE_TRACKING = {**copy.deepcopy(BASE_SIM1), "guidance": "tracking", "tracking": TRACKING}


def _set(node: Any, parts: list[str], value: Any) -> None:
    for part in parts[:-1]:
        node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
    last = parts[-1]
    if isinstance(node, list):
        if value is DELETE:
            del node[int(last)]
        else:
            node[int(last)] = value
    elif value is DELETE:
        del node[last]
    else:
        node[last] = value


def with_changes(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    """A deep copy of ``base`` with dotted-key ``changes`` (integer parts index lists)."""
    data = copy.deepcopy(base)
    for key, value in changes.items():
        _set(data, key.split("."), value)
    return data


def write_toml(folder: Path, data: dict[str, Any], name: str = "scenario.toml") -> Path:
    """Write ``data`` as TOML and check that the file reads back to the same data."""
    text = toml_writer.dumps(data)
    assert _same(tomllib.loads(text), data), "the TOML writer changed the data"
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


def _same(a: Any, b: Any) -> bool:
    """Equality that treats NaN as equal to NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def load_error(path: Path) -> InputError:
    with pytest.raises(InputError) as info:
        quadfield.load_scenario(path)
    return info.value


def assert_one_clear_line(err: InputError, path: Path) -> None:
    """The message is one line that names the file, and is built from where/key/problem."""
    assert err.where == str(path)
    assert str(path) in err.message
    assert "\n" not in err.message
    assert err.problem
    assert str(err) == err.message
    if err.key:
        assert err.message == f"{path}: key '{err.key}': {err.problem}"
    else:
        assert err.message == f"{path}: {err.problem}"


def test_the_bases_are_valid(tmp_path):
    for i, base in enumerate((BASE_SIM1, BASE_SIM3, BASE_TRACKING)):
        scenario = quadfield.load_scenario(write_toml(tmp_path, base, f"base{i}.toml"))
        assert isinstance(scenario, Scenario)


TRACK = {"guidance": "tracking", "tracking": TRACKING}
CASES = [
    # (id, changes, base, expected key (or tuple of accepted keys), words in the problem)
    ("unknown top-level key", {"bogus": 1}, BASE_SIM1, "bogus", ["unknown key"]),
    ("unknown nested key", {"gains.k_z": 1.0}, BASE_SIM1, "gains.k_z", ["unknown key"]),
    (
        "unknown obstacle key",
        {"obstacles.0.height_m": 3.0},
        BASE_SIM1,
        "obstacles.0.height_m",
        ["unknown key"],
    ),
    (
        "unknown vehicle key",
        {"vehicle.colour": "red"},
        BASE_SIM1,
        "vehicle.colour",
        ["unknown key"],
    ),
    ("string for a number", {"dt_s": "fast"}, BASE_SIM1, "dt_s", ["number", "fast"]),
    ("numeric string for a number", {"gains.k_a": "3"}, BASE_SIM1, "gains.k_a", ["number"]),
    ("bool for a number", {"dt_s": True}, BASE_SIM1, "dt_s", ["number", "True"]),
    (
        "bool for a vector entry",
        {"start.position_m.0": False},
        BASE_SIM1,
        "start.position_m.0",
        ["number"],
    ),
    ("number for a string", {"name": 3}, BASE_SIM1, "name", ["string"]),
    ("number for a preset name", {"vehicle.preset": 1.5}, BASE_SIM1, "vehicle.preset", ["string"]),
    ("number for a choice", {"navigation.repulsion": 1}, BASE_SIM1, "navigation.repulsion", []),
    ("unknown choice", {"navigation.repulsion": "all"}, BASE_SIM1, "navigation.repulsion", ["all"]),
    ("table for a number", {"gains.k_a": {"value": 3.0}}, BASE_SIM1, "gains.k_a", []),
    ("nan", {"dt_s": math.nan}, BASE_SIM1, "dt_s", ["finite"]),
    ("inf", {"duration_s": math.inf}, BASE_SIM1, "duration_s", ["finite"]),
    (
        "-inf in a vector",
        {"goal.position_m.2": -math.inf},
        BASE_SIM1,
        "goal.position_m.2",
        ["finite"],
    ),
    ("nan yaw", {"start.yaw_rad": math.nan}, BASE_SIM1, "start.yaw_rad", ["finite"]),
    (
        "nan vehicle parameter",
        {"vehicle.mass_kg": math.nan},
        BASE_SIM1,
        "vehicle.mass_kg",
        ["finite"],
    ),
    ("negative mass", {"vehicle.mass_kg": -1}, BASE_SIM1, "vehicle.mass_kg", ["> 0"]),
    ("zero mass", {"vehicle.mass_kg": 0.0}, BASE_SIM1, "vehicle.mass_kg", ["> 0"]),
    (
        "negative inertia",
        {"vehicle.inertia_z_kg_m2": -0.4},
        BASE_SIM1,
        "vehicle.inertia_z_kg_m2",
        ["> 0"],
    ),
    ("negative drag", {"vehicle.drag_x": -0.1}, BASE_SIM1, "vehicle.drag_x", [">= 0"]),
    (
        "negative radius",
        {"obstacles.0.radius_m": -1.0},
        BASE_SIM1,
        "obstacles.0.radius_m",
        ["greater than 0"],
    ),
    (
        "zero radius",
        {"obstacles.0.radius_m": 0.0},
        BASE_SIM1,
        "obstacles.0.radius_m",
        ["greater than 0"],
    ),
    (
        "negative bounding sphere",
        {"navigation.radius_m": -0.5},
        BASE_SIM1,
        "navigation.radius_m",
        [],
    ),
    ("zero duration", {"duration_s": 0.0}, BASE_SIM1, "duration_s", ["greater than 0"]),
    ("negative dt", {"dt_s": -0.001}, BASE_SIM1, "dt_s", ["greater than 0"]),
    (
        "unknown obstacle type",
        {"obstacles.0.type": "cone"},
        BASE_SIM1,
        ("obstacles.0", "obstacles.0.type"),
        ["cone", "type"],
    ),
    (
        "obstacle without type",
        {"obstacles.0.type": DELETE},
        BASE_SIM1,
        ("obstacles.0", "obstacles.0.type"),
        ["type"],
    ),
    (
        "cylinder with a 4-D centre",
        {"obstacles.0.center_m": [3.0, 5.0, 1.0, 2.0]},
        BASE_SIM1,
        "obstacles.0.center_m",
        [],
    ),
    ("short position", {"start.position_m": [0.0, 0.0]}, BASE_SIM1, "start.position_m.2", []),
    ("missing start", {"start": DELETE}, BASE_SIM1, "start", ["required"]),
    (
        "missing goal position",
        {"goal.position_m": DELETE},
        BASE_SIM1,
        "goal.position_m",
        ["required"],
    ),
    (
        "start inside an obstacle",
        {"start.position_m": [3.0, 5.5, 7.0]},
        BASE_SIM1,
        "start.position_m",
        ["inside", "obstacle 0"],
    ),
    (
        "goal inside an obstacle",
        {"goal.position_m": [3.2, 4.6, 0.0]},
        BASE_SIM1,
        "goal.position_m",
        ["inside", "obstacle 0"],
    ),
    (
        "goal inside the second obstacle",
        {"goal.position_m": [13.0, 13.5, 7.0]},
        BASE_SIM3,
        "goal.position_m",
        ["inside", "obstacle 1"],
    ),
    (
        "start's bounding sphere overlaps an obstacle",
        {"start.position_m": [3.0, 3.7, 7.0]},
        BASE_SIM1,
        "start.position_m",
        ["bounding sphere", "navigation.radius_m", "obstacle 0"],
    ),
    (
        "a larger bounding sphere makes the start overlap",
        {"navigation.radius_m": 6.0},
        BASE_SIM1,
        "start.position_m",
        ["bounding sphere"],
    ),
    ("dt too large", {"dt_s": 0.05}, BASE_SIM1, "dt_s", ["too large", "0.01"]),
    (
        "dt too large for the poles",
        {"gains.k_psi": 1000.0, "gains.k_y": 1.0},
        BASE_SIM1,
        "dt_s",
        ["pole"],
    ),
    (
        "output_dt not a multiple of dt",
        {"output_dt_s": 0.0015},
        BASE_SIM1,
        "output_dt_s",
        ["multiple", "dt_s"],
    ),
    ("output_dt below dt", {"output_dt_s": 0.0005}, BASE_SIM1, "output_dt_s", ["multiple"]),
    (
        "duration not a multiple of output_dt",
        {"duration_s": 60.005},
        BASE_SIM1,
        "duration_s",
        ["multiple", "output_dt_s"],
    ),
    ("k_jerk = 0", {"gains.k_jerk": 0.0}, BASE_SIM1, "gains", ["unstable", "position"]),
    ("k_a = 0", {"gains.k_a": 0.0}, BASE_SIM1, "gains", ["unstable", "position"]),
    (
        "positive gains with RHP roots",
        {"gains.k_vel": 1000.0},
        BASE_SIM1,
        "gains",
        ["unstable", "Hurwitz"],
    ),
    ("k_psi = 0", {"gains.k_psi": 0.0}, BASE_SIM1, "gains", ["unstable", "yaw"]),
    ("negative gain", {"gains.k_r": -5.0}, BASE_SIM1, "gains.k_r", []),
    (
        "tracking guidance without [tracking]",
        {"guidance": "tracking"},
        BASE_SIM1,
        "tracking",
        ["[tracking]"],
    ),
    ("unknown guidance", {"guidance": "magic"}, BASE_SIM1, "guidance", ["magic"]),
    (
        "non-Hurwitz tracking poles",
        {"tracking.poles_position": [1.0, -2.0, -3.0, -4.0]},
        BASE_TRACKING,
        "tracking.poles_position",
        ["left half-plane"],
    ),
    (
        "unpaired complex tracking pole",
        {"tracking.poles_position": [[-1.0, 1.0], -2.0, -3.0, -4.0]},
        BASE_TRACKING,
        "tracking.poles_position",
        ["conjugate"],
    ),
    (
        "RHP complex yaw poles",
        {"tracking.poles_yaw": [[1.0, 2.0], [1.0, -2.0]]},
        BASE_TRACKING,
        "tracking.poles_yaw",
        ["left half-plane"],
    ),
    (
        "wrong number of poles",
        {"tracking.poles_position": [-1.0, -2.0, -3.0]},
        BASE_TRACKING,
        "tracking.poles_position",
        ["4"],
    ),
    (
        "tracking without a reference",
        {"tracking.reference": DELETE},
        BASE_TRACKING,
        "tracking.reference",
        ["required"],
    ),
    (
        "waypoint times not increasing",
        {"tracking.reference.times_s": [0.0, 6.0, 5.0]},
        BASE_TRACKING,
        "tracking.reference.times_s",
        ["increase"],
    ),
    (
        "unknown reference type",
        {"tracking.reference.type": "spiral"},
        BASE_TRACKING,
        ("tracking.reference", "tracking.reference.type"),
        ["spiral"],
    ),
    ("unknown sensing", {"sensing": "laser-x"}, BASE_SIM1, "sensing", []),
    (
        "min_cos out of (0, 1)",
        {"limits.min_cos": 1.5},
        BASE_SIM1,
        "limits.min_cos",
        ["less than 1"],
    ),
]


@pytest.mark.parametrize(
    ("changes", "base", "key", "words"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_malformed_scenario_file_names_the_key(tmp_path, changes, base, key, words):
    path = write_toml(tmp_path, with_changes(base, changes))
    err = load_error(path)
    assert_one_clear_line(err, path)
    accepted = key if isinstance(key, tuple) else (key,)
    assert err.key in accepted, err.message
    for word in words:
        assert word in err.problem, err.message


def test_several_problems_are_one_line_naming_every_key(tmp_path):
    path = write_toml(
        tmp_path, with_changes(BASE_SIM1, {"dt_s": "x", "gains.k_a": "y", "bogus": 1})
    )
    err = load_error(path)
    assert_one_clear_line(err, path)
    assert err.key == "dt_s"
    assert "key 'gains.k_a': Input should be a valid number (got 'y')" in err.problem
    assert "key 'bogus': unknown key" in err.problem


def test_a_fragment_missing_two_keys_names_both(tmp_path):
    """The README's tracking fragment alone: both missing keys in one line."""
    path = tmp_path / "fragment.toml"
    path.write_text(
        'guidance = "tracking"\n[tracking.reference]\ntype = "line"\nstart_m = [0, 0, 7]\n'
    )
    err = load_error(path)
    assert_one_clear_line(err, path)
    for key in ("start", "goal", "tracking.reference.end_m", "tracking.reference.duration_s"):
        assert f"'{key}'" in err.message


def test_unknown_builtin_name_lists_the_builtins():
    with pytest.raises(InputError) as info:
        quadfield.load_scenario("report-sim9")
    err = info.value
    assert "report-sim9" in err.where
    assert "\n" not in err.message
    for name in quadfield.builtin_names():
        assert name in err.problem


@pytest.mark.parametrize("name", ["missing.toml", "sub/dir/missing.toml", "nowhere/scenario"])
def test_missing_file_names_the_path(tmp_path, name):
    path = tmp_path / name
    err = load_error(path)
    assert_one_clear_line(err, path)
    assert "no such" in err.problem


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\n[gains\nk_a = 3\n')
    err = load_error(path)
    assert_one_clear_line(err, path)
    assert "invalid TOML" in err.problem
    assert "line 2" in err.problem


def test_duplicate_key_is_invalid_toml(tmp_path):
    path = tmp_path / "twice.toml"
    path.write_text(toml_writer.dumps(BASE_SIM1) + "\n[gains]\nk_a = 4.0\n")
    err = load_error(path)
    assert_one_clear_line(err, path)
    assert "invalid TOML" in err.problem


def test_file_that_is_not_utf8_names_the_file(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    err = load_error(path)
    assert_one_clear_line(err, path)


def test_empty_file_reports_the_missing_start(tmp_path):
    path = tmp_path / "empty.toml"
    path.write_text("")
    err = load_error(path)
    assert_one_clear_line(err, path)
    assert err.key in ("start", "goal")


def test_unknown_vehicle_preset_in_a_builtin_names_the_key():
    with pytest.raises(InputError) as info:
        quadfield.load_scenario("report-sim1", ["vehicle.preset=no-such-quad"])
    assert info.value.key == "vehicle.preset"
    assert "no-such-quad" in info.value.message


def test_unknown_vehicle_preset_in_a_file_names_the_file(tmp_path):
    path = write_toml(tmp_path, with_changes(BASE_SIM1, {"vehicle.preset": "no-such-quad"}))
    err = load_error(path)
    assert err.key == "vehicle.preset"
    assert "unknown preset" in err.problem
    assert_one_clear_line(err, path)


@pytest.mark.parametrize("key", ["line", "gains.sphere"])
def test_unknown_key_named_like_a_tag_is_named(tmp_path, key):
    path = write_toml(tmp_path, with_changes(BASE_SIM1, {key: 1}))
    err = load_error(path)
    assert err.key == key


def test_unknown_key_with_a_newline_is_one_line(tmp_path):
    path = write_toml(tmp_path, with_changes(BASE_SIM1, {"a\nb": 1}))
    err = load_error(path)
    assert "\n" not in err.message


def test_unstable_gains_message_is_one_line(tmp_path):
    # beyond the gains' bound (1e6) the bound refuses it; within it, the stability rule
    path = write_toml(tmp_path, with_changes(BASE_SIM1, {"gains.k_acc": 133333333333333.33}))
    err = load_error(path)
    assert err.key == "gains.k_acc"
    assert "\n" not in err.message
    path = write_toml(tmp_path, with_changes(BASE_SIM1, {"gains.k_acc": 0.0}))
    err = load_error(path)
    assert err.key == "gains"
    assert "\n" not in err.message


@pytest.mark.parametrize(
    "changes",
    [
        {"dt_s": 1e-320},
        {"output_dt_s": 1e300, "duration_s": 1e300},
    ],
    ids=["subnormal dt", "huge output_dt"],
)
def test_step_ratio_overflow_is_an_input_error(tmp_path, changes):
    path = write_toml(tmp_path, with_changes(BASE_SIM1, changes))
    err = load_error(path)
    assert err.key in ("dt_s", "output_dt_s", "duration_s")


# --- property-based: arbitrary broken files ---------------------------------------------------

TEXT = st.text(
    alphabet=st.characters(exclude_categories=("Cs",), exclude_characters="/"), max_size=12
)
"""Junk text. '/' is left out because a vehicle preset that names an existing path is read
from disk."""
KEYS = st.one_of(
    st.text(
        alphabet=st.characters(exclude_categories=("Cs", "Cc"), max_codepoint=0xFFFF), max_size=8
    ),
    st.sampled_from(["type", "radius_m", "center_m", "position_m", "preset", "tracking", "k_a"]),
)
"""Junk keys: no control characters (test_unknown_key_with_a_newline_is_one_line) and only the
basic multilingual plane (test_overrides.py::test_toml_writer_round_trips_any_key)."""
SCALARS = st.one_of(
    TEXT,
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(
        [0, -1, -1e-9, 1e308, -1e308, 5e-324, math.nan, math.inf, -math.inf, 0.05, "", "sphere",
         "cylinder", "waypoints", "sum", "tracking", "report"]
    ),
)  # fmt: skip
JUNK = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(KEYS, inner, max_size=3),
    max_leaves=8,
)


def _nodes(node: Any, path: tuple = ()) -> list[tuple]:
    """Paths of every node under ``node`` (not the root itself)."""
    out = []
    items = (
        node.items()
        if isinstance(node, dict)
        else enumerate(node)
        if isinstance(node, list)
        else ()
    )
    for k, v in items:
        out.append((*path, k))
        out += _nodes(v, (*path, k))
    return out


def _get(node: Any, path: tuple) -> Any:
    for k in path:
        node = node[k]
    return node


def broken_scenario(draw: Any) -> dict[str, Any]:
    """Draw a scenario dict: a valid base with 1-3 random insertions, replacements, deletions."""
    data = copy.deepcopy(draw(st.sampled_from([BASE_SIM1, BASE_SIM3, BASE_TRACKING])))
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["insert", "replace", "delete"]))
        nodes = _nodes(data)
        if kind == "insert" or not nodes:
            tables = [()] + [p for p in nodes if isinstance(_get(data, p), dict)]
            table = _get(data, draw(st.sampled_from(tables)))
            table[draw(KEYS)] = draw(JUNK)
            continue
        path = draw(st.sampled_from(nodes))
        parent = _get(data, path[:-1])
        if kind == "replace":
            parent[path[-1]] = draw(JUNK)
        else:
            del parent[path[-1]]
    return data


def _check_loads_or_input_error(path: Path, data: dict[str, Any], base_vehicle: Any) -> None:
    try:
        scenario = quadfield.load_scenario(path)
    except InputError as err:
        assert "\n" not in err.message, err.message
        assert err.problem
        if data.get("vehicle") == base_vehicle:
            assert err.where == str(path), err.message
    else:
        assert isinstance(scenario, Scenario)


@settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(st.data())
def test_broken_files_load_or_raise_input_error(data):
    scenario = broken_scenario(data.draw)
    with tempfile.TemporaryDirectory() as folder:
        path = write_toml(Path(folder), scenario)
        _check_loads_or_input_error(path, scenario, BASE_SIM1["vehicle"])


@settings(
    max_examples=100,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(
    base=st.sampled_from([BASE_SIM1, BASE_SIM3, BASE_TRACKING]),
    table=st.sampled_from(["", "gains", "start", "vehicle", "navigation", "obstacles.0", "limits"]),
    name=st.from_regex(r"[a-z][a-z0-9_]{0,10}", fullmatch=True),
    value=JUNK,
)
def test_inserted_unknown_key_is_named(base, table, name, value):
    key = f"{table}.x_{name}" if table else f"x_{name}"
    with tempfile.TemporaryDirectory() as folder:
        path = write_toml(Path(folder), with_changes(base, {key: value}))
        err = load_error(path)
    assert err.key == key
    assert err.problem == "unknown key"


def _cli() -> list[str]:
    script = Path(sys.executable).with_name("quadfield")
    return [str(script)] if script.exists() else [sys.executable, "-m", "quadfield.cli"]


@pytest.mark.slow
@settings(
    max_examples=5,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(st.data())
def test_broken_files_through_the_cli_exit_2_without_traceback(data):
    scenario = broken_scenario(data.draw)
    scenario[f"x_{data.draw(st.from_regex(r'[a-z]{1,8}', fullmatch=True))}"] = data.draw(JUNK)
    with tempfile.TemporaryDirectory() as folder:
        path = write_toml(Path(folder), scenario)
        with pytest.raises(InputError) as info:  # never start a simulation from here
            quadfield.load_scenario(path)
        proc = subprocess.run(
            [*_cli(), "run", str(path), "--no-figures", "--out", str(Path(folder) / "out")],
            capture_output=True,
            text=True,
            timeout=120,
            env={**os.environ, "MPLBACKEND": "Agg"},
        )
        assert not (Path(folder) / "out").exists()
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"error: {info.value.where}")
