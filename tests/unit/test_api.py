"""The Python API refuses what the command line refuses, with the same key and problem."""

from __future__ import annotations

import pytest
from pydantic import ValidationError
from typer.testing import CliRunner

import quadfield
from quadfield.cli import app
from quadfield.errors import InputError
from quadfield.scenario.schema import Scenario


def cli_error(*sets: str) -> str:
    args = ["run", "report-sim1", "--no-figures", "--out", "/nonexistent/never"]
    for s in sets:
        args += ["--set", s]
    out = CliRunner().invoke(app, args)
    assert out.exit_code == 2
    return out.output


def problem_of(exc: InputError) -> str:
    return f"key '{exc.key}': {exc.problem}"


def test_model_validate_refuses_a_step_validation_refuses():
    raw = quadfield.load_scenario("report-sim1").model_dump()
    raw["dt_s"] = 0.05
    with pytest.raises(ValidationError) as info:
        Scenario.model_validate(raw)
    assert "0.05 s is too large: at most 0.01 s" in str(info.value)
    with pytest.raises(InputError) as cli_like:
        quadfield.load_scenario("report-sim1", ["dt_s=0.05"])
    assert problem_of(cli_like.value) in cli_error("dt_s=0.05")


def test_simulate_refuses_a_copy_that_skipped_validation():
    sc = quadfield.load_scenario("report-sim1")
    bad = sc.model_copy(update={"gains": sc.gains.model_copy(update={"k_a": -1})})
    with pytest.raises(InputError) as info:
        quadfield.simulate(bad)
    assert info.value.key == "gains.k_a"
    assert problem_of(info.value) in cli_error("gains.k_a=-1")


def test_simulate_refuses_a_constructed_scenario():
    sc = quadfield.load_scenario("report-sim1")
    bad = Scenario.model_construct(**{**dict(sc), "dt_s": 0.05})
    with pytest.raises(InputError) as info:
        quadfield.simulate(bad)
    assert info.value.key == "dt_s"
    assert problem_of(info.value) in cli_error("dt_s=0.05")


def test_simulate_refuses_what_is_not_a_scenario_and_an_unknown_plant():
    with pytest.raises(InputError, match="expected a Scenario"):
        quadfield.simulate({"dt_s": 0.001})  # type: ignore[arg-type]
    with pytest.raises(InputError, match="unknown plant 'gazebo'"):
        quadfield.simulate(quadfield.load_scenario("report-sim1"), "gazebo")


def test_with_overrides_derives_and_validates_like_set():
    sc = quadfield.load_scenario("report-sim1")
    derived = sc.with_overrides({"gains.k_a": 5, "obstacles.0.radius_m": 1.5, "duration_s": 2})
    assert derived.gains.k_a == 5.0 and derived.obstacles[0].radius_m == 1.5
    assert derived == quadfield.load_scenario(
        "report-sim1", ["gains.k_a=5", "obstacles.0.radius_m=1.5", "duration_s=2"]
    )
    assert sc.gains.k_a == 3.0  # the original is unchanged
    assert quadfield.simulate(derived).metrics["end_time_s"] == 2.0
    for overrides, key in (
        ({"gains.k_a": -1}, "gains.k_a"),
        ({"dt_s": 0.05}, "dt_s"),
        ({"obstacles.7.radius_m": 1}, "obstacles.7.radius_m"),
        ({"gains.bogus": 1}, "gains.bogus"),
        ({"dt_s": float("nan")}, "dt_s"),
    ):
        with pytest.raises(InputError) as info:
            sc.with_overrides(overrides)
        assert info.value.key == key
    with pytest.raises(InputError, match="mapping"):
        sc.with_overrides(["gains.k_a=5"])  # type: ignore[arg-type]


def test_a_validated_scenario_is_not_validated_twice(monkeypatch):
    """``simulate`` trusts a scenario whose validation still holds (the vehicle is loaded
    once) and validates anything derived without validation."""
    from quadfield.scenario import checks

    sc = quadfield.load_scenario("report-sim1", ["duration_s=0.1"])
    calls = []
    real = checks.check_scenario
    monkeypatch.setattr(checks, "check_scenario", lambda s: calls.append(s) or real(s))
    quadfield.simulate(sc)
    assert calls == []
    quadfield.simulate(sc.model_copy(update={"duration_s": 0.2}))
    assert len(calls) == 1


def test_dir_of_a_result_lists_its_signals():
    res = quadfield.simulate(quadfield.load_scenario("report-sim1", ["duration_s=0.1"]))
    names = dir(res)
    for signal in ("t", "x", "psi", "rho", "rho_est", "F4", "U1_ddot"):
        assert signal in names
    assert "metrics" in names and "to_csv" in names


def test_input_errors_cross_process_boundaries_whole():
    import pickle

    err = InputError("a.toml", "dt_s", "0.05 s is too large")
    again = pickle.loads(pickle.dumps(err))
    assert (again.where, again.key, again.problem, again.message) == (
        err.where, err.key, err.problem, err.message
    )  # fmt: skip
