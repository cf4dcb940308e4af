"""The loop runs in chunks (so that Ctrl-C is honoured): a run cut into chunks of any size is,
bit for bit, the run in one piece."""

from __future__ import annotations

import numpy as np
import pytest

import quadfield
from quadfield.sim.compile import compile_run
from quadfield.sim.driver import C_DONE, C_K, end_of, new_carry, run_loop


def fly(scenario, plant: str, chunk: int | None):
    run = compile_run(scenario, plant)
    carry = new_carry(run.x0, run.outputs.metrics)
    last = run.spec.config.n_steps
    calls = 0
    while carry[C_DONE] == 0.0:
        stop = last + 1 if chunk is None else min(int(carry[C_K]) + chunk, last + 1)
        run_loop(run.spec, run.scratch, run.outputs, run.rng, carry, stop)
        calls += 1
    end = end_of(carry)
    return run.outputs.rows[: end.n_rows].copy(), run.outputs.metrics.copy(), end, calls


@pytest.mark.parametrize(
    ("name", "sets", "plant"),
    [
        ("report-sim2", ["duration_s=3"], "model"),
        ("report-sim2", ["duration_s=3", 'sensing="laser"', "laser.noise_std_m=0.01"], "model"),
        ("report-sim1", ["duration_s=3"], "chain"),
        ("report-sim1", ["goal.position_m=[3, 3.7, 7]", "duration_s=120"], "model"),
    ],
)
def test_chunks_of_any_size_give_the_run_in_one_piece(name, sets, plant):
    scenario = quadfield.load_scenario(name, sets)
    rows, metrics, end, calls = fly(scenario, plant, None)
    assert calls == 1
    for chunk in (1, 7, 100, 1023):
        c_rows, c_metrics, c_end, c_calls = fly(scenario, plant, chunk)
        assert c_calls > 1
        np.testing.assert_array_equal(c_rows, rows)
        np.testing.assert_array_equal(c_metrics, metrics)
        np.testing.assert_array_equal(np.array(c_end, float), np.array(end, float))  # NaN == NaN


def test_a_run_stopped_early_stays_stopped():
    """A trapped run (the goal inside a cylinder's influence) ends before its duration; more calls do
    nothing."""
    scenario = quadfield.load_scenario(
        "report-sim1", ["goal.position_m=[3, 3.7, 7]", "duration_s=120"]
    )
    run = compile_run(scenario, "model")
    carry = new_carry(run.x0, run.outputs.metrics)
    while not run_loop(run.spec, run.scratch, run.outputs, run.rng, carry, 10**9):
        pass
    assert end_of(carry).status == quadfield.sim.status.Status.TRAPPED
    before = carry.copy()
    assert run_loop(run.spec, run.scratch, run.outputs, run.rng, carry, 10**9)
    np.testing.assert_array_equal(carry, before)
