"""Hostile inputs through the ``quadfield`` command (in-process through ``run_cli`` when the
package has it, else as a subprocess): a refusal exits 2 with exactly one ``error: `` line and
no traceback or warning; an accepted ``run`` exits 0 with strict finite metrics.json, finite
trajectory.csv and obstacle integrity; what ``world`` prints loads and flies."""

from __future__ import annotations

import drivers
import hostile
import pytest
from conftest import DEEP_ONLY, fuzz_settings
from hypothesis import given
from hypothesis import strategies as st
from test_fuzz_api import check

CLI_CLASSES = [c for c in hostile.GENERATORS if c not in hostile.API_ONLY]
FAST = [
    "malformed_toml",
    "hostile_number",
    "set_override",
    "preset",
    "world_cli",
    "rotorpy",
    "obstacle_extreme",
    "deep_nesting",
    "hostile_string",
]
SCALE = 1.0 if drivers.in_process_cli() else 0.34
"""Fewer examples when every command costs a process start (about 1 s)."""


@pytest.mark.parametrize("cls", FAST)
@fuzz_settings(scale=SCALE)
@given(rng=st.randoms(use_true_random=False))
def test_cli_refuses_in_one_line_or_runs(worker, cls, rng):
    check(worker, hostile.make_case(rng, cls, "cli"))


@pytest.mark.slow
@DEEP_ONLY
@pytest.mark.parametrize("cls", CLI_CLASSES)
@fuzz_settings(scale=4)
@given(rng=st.randoms(use_true_random=False))
def test_cli_many(worker, cls, rng):
    check(worker, hostile.make_case(rng, cls, "cli"))


def test_cli_subprocess_refuses_a_fifo_preset(worker):
    """A preset that is a named pipe must not block the command (a separate process)."""
    case = hostile.scenario_case(
        "preset",
        dict(hostile.BASE_SCENARIO, vehicle={"preset": "{dir}/vehicle.toml"}),
        route="cli",
        files={"vehicle.toml": "@fifo"},
    )
    case.subprocess = True
    check(worker, case)
