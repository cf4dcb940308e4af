"""The API keeps the CLI's promises (design §13): a validated scenario is immutable all the
way down, an object changed past validation is validated afresh before it flies, and every
public loader and converter refuses arguments of the wrong type with one InputError (never a
TypeError, AttributeError or IndexError traceback).
"""

from __future__ import annotations

import copy
import math
import pickle
import tomllib
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import BaseModel, ValidationError

import quadfield
from quadfield import InputError, Scenario
from quadfield.scenario.loader import builtin_names, checked, scenario_from_dict
from quadfield.vehicles.params import load_preset
from quadfield.world.generators import describe_generator, generate, world_to_scenario_dict
from quadfield.world.rotorpy import load_rotorpy_world

SCENARIOS = [quadfield.load_scenario(name) for name in builtin_names()]
TRACKING = scenario_from_dict(
    {
        "start": {"position_m": [0, 0, 7]},
        "goal": {"position_m": [4, 0, 7]},
        "guidance": "tracking",
        "duration_s": 10.0,
        "obstacles": [
            {"type": "sphere", "center_m": [2, 5, 7], "radius_m": 1},
            {"type": "cylinder", "center_m": [2, -5, 7], "radius_m": 1, "length_m": 3},
        ],
        "tracking": {
            "reference": {
                "type": "waypoints",
                "points": [[0, 0, 7, 0], [2, 1, 7.5, 0.3], [4, 0, 7, 0]],
                "times_s": [0, 5, 10],
            },
            "poles_position": [[-1, 1], [-1, -1], -2, -3],
        },
        "rotor_limits": {"max_force_N": 100.0},
    },
    "scenario 'tracking'",
)
ALL = [*SCENARIOS, TRACKING]


def _walk(value: Any, path: str = "") -> list[tuple[str, Any]]:
    """Every value reachable from a scenario, with its dotted path."""
    found = [(path, value)]
    if isinstance(value, BaseModel):
        for name in type(value).model_fields:
            found += _walk(getattr(value, name), f"{path}.{name}")
    elif isinstance(value, tuple):
        for i, item in enumerate(value):
            found += _walk(item, f"{path}.{i}")
    return found


@pytest.mark.parametrize("sc", ALL, ids=lambda s: s.name)
def test_a_validated_scenario_holds_only_immutable_values(sc):
    for path, value in _walk(sc):
        assert isinstance(value, BaseModel | tuple | str | int | float | Enum | type(None)), path
        assert not isinstance(value, list | dict | set | bytearray | np.ndarray), path
        if isinstance(value, BaseModel):
            assert type(value).model_config.get("frozen"), path
    with pytest.raises(AttributeError):
        sc.obstacles.append(sc.obstacles[0] if sc.obstacles else None)  # type: ignore[attr-defined]
    with pytest.raises(ValidationError):
        sc.dt_s = 1.0  # type: ignore[misc]
    hash(sc)  # hashable all the way down


@pytest.mark.parametrize("sc", ALL, ids=lambda s: s.name)
def test_round_trips_keep_the_scenario(sc):
    """TOML (``quadfield show``), pickling and copies give the same scenario, still checked."""
    back = scenario_from_dict(tomllib.loads(quadfield.scenario_to_toml(sc)), "x")
    assert back == sc
    clone = pickle.loads(pickle.dumps(sc))
    assert clone == sc and checked(clone) == sc
    assert checked(sc.model_copy()) == sc
    assert checked(copy.deepcopy(sc)) == sc


# --- changed past validation: validated afresh -----------------------------------------------

BAD_UPDATES: list[dict[str, Any]] = [
    {"dt_s": math.nan},
    {"dt_s": 5e-324},
    {"dt_s": -1.0},
    {"duration_s": math.inf},
    {"output_dt_s": 0.0},
    {"obstacles": [{"type": "sphere"}]},
    {"obstacles": "x"},
    {"guidance": "tracking"},
    {"sensing": "sonar"},
    {"start": None},
    {"name": 5},
]


def _nested_bad(sc: Scenario) -> list[Scenario]:
    """Scenarios whose nested tables were changed past validation."""
    return [
        sc.model_copy(update={"gains": sc.gains.model_copy(update={"k_a": math.nan})}),
        sc.model_copy(update={"navigation": sc.navigation.model_copy(update={"rho_max_m": 1e-9})}),
        sc.model_copy(update={"limits": sc.limits.model_copy(update={"divergence_m": 1e-3})}),
        sc.model_copy(
            update={"laser": sc.laser.model_copy(update={"rate_hz": 5e-324}), "sensing": "laser"}
        ),
        sc.model_copy(
            update={"start": sc.start.model_copy(update={"position_m": (1e308, 0.0, 0.0)})}
        ),
    ]


@pytest.mark.parametrize("update", BAD_UPDATES, ids=repr)
def test_model_copy_with_a_bad_value_is_refused_before_it_flies(update):
    for sc in (SCENARIOS[0], TRACKING):
        if sc.guidance == update.get("guidance"):
            continue
        bad = sc.model_copy(update=update)
        with pytest.raises(InputError) as info:
            checked(bad)
        assert "\n" not in info.value.message
        with pytest.raises(InputError):
            quadfield.simulate(bad)


def test_nested_changes_and_writes_past_the_frozen_model_are_refused():
    for sc in (SCENARIOS[0], TRACKING):
        for bad in _nested_bad(sc):
            with pytest.raises(InputError):
                checked(bad)
        forced = sc.model_copy()
        object.__setattr__(forced, "dt_s", math.nan)  # past the frozen model
        with pytest.raises(InputError, match="dt_s"):
            checked(forced)
        with pytest.raises(InputError, match="dt_s"):
            quadfield.simulate(forced)
        built = Scenario.model_construct(**{**dict(sc), "duration_s": -1.0})
        with pytest.raises(InputError, match="duration_s"):
            checked(built)


@given(st.sampled_from(["dt_s", "duration_s", "output_dt_s"]), st.floats(allow_nan=True))
@settings(max_examples=80, deadline=None)
def test_any_copied_step_is_validated_like_a_loaded_one(key, value):
    """``checked(model_copy(update=...))`` accepts exactly what loading accepts."""
    sc = SCENARIOS[0]
    try:
        expected: Any = sc.with_overrides({key: value})
    except InputError as exc:
        expected = exc
    try:
        got: Any = checked(sc.model_copy(update={key: value}))
    except InputError as exc:
        got = exc
    if isinstance(expected, InputError):
        assert isinstance(got, InputError) and got.key == expected.key
    else:
        assert got == expected


def test_an_unchanged_copy_is_not_validated_again():
    sc = SCENARIOS[0]
    assert checked(sc) is sc
    same = sc.model_copy()
    assert checked(same) is same  # its fields are the very values validated
    changed = sc.model_copy(update={"duration_s": 20.0})
    assert checked(changed) is not changed and checked(changed).duration_s == 20.0


# --- wrong argument types --------------------------------------------------------------------

anything = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.floats(),
    st.complex_numbers(),
    st.binary(max_size=5),
    st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    st.tuples(st.integers()),
    st.just(object()),
    st.just(np.float64(1.0)),
    st.just(np.zeros(3)),
    st.sets(st.integers(), max_size=2),
)


@given(anything)
@settings(max_examples=150, deadline=None)
def test_public_loaders_refuse_wrong_types_with_input_error(value):
    sc = SCENARIOS[0]
    calls = [
        lambda: quadfield.load_scenario(value),
        lambda: quadfield.load_scenario("report-sim1", value),
        lambda: quadfield.load_scenario("report-sim1", [value]),
        lambda: sc.with_overrides(value),
        lambda: (
            sc.with_overrides({value: 1}) if _hashable(value) else sc.with_overrides({"x": value})
        ),
        lambda: generate(value),
        lambda: generate("random_spheres", value),
        lambda: generate("random_spheres", 0, count=value),
        lambda: describe_generator(value),
        lambda: load_rotorpy_world(value),
        lambda: load_preset(value),
        lambda: scenario_from_dict(value, "x"),
        lambda: world_to_scenario_dict(value),
        lambda: quadfield.scenario_to_toml(value),
        lambda: quadfield.simulate(value),
    ]
    for call in calls:
        try:
            call()
        except InputError as exc:
            assert "\n" not in exc.message
        # anything else (TypeError, AttributeError ...) fails the test


def _hashable(value: Any) -> bool:
    try:
        hash(value)
    except TypeError:
        return False
    return True


def test_a_string_of_overrides_is_refused_not_split_into_characters():
    with pytest.raises(InputError, match="list of 'key=value' texts, got str"):
        quadfield.load_scenario("report-sim1", "gains.k_a=4")
    assert quadfield.load_scenario("report-sim1", ("gains.k_a=4",)).gains.k_a == 4.0
    with pytest.raises(InputError, match="mapping of dotted keys"):
        SCENARIOS[0].with_overrides("gains.k_a=4")  # type: ignore[arg-type]
    with pytest.raises(InputError):
        quadfield.load_scenario(Path("/nonexistent/x.toml"))
