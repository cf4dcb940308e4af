"""Hostile inputs through the library API: every class generated many ways (hypothesis hands
each generator its random source), run in the worker, judged by the oracles.

An input is accepted (and then flown for 2 s with finite outputs and obstacle integrity) or
refused with one ``InputError`` whose message is one line of at most 1 000 printable
characters; anything else fails the test with the case that did it.
"""

from __future__ import annotations

import drivers
import hostile
import pytest
from conftest import DEEP_ONLY, fuzz_settings
from hypothesis import given
from hypothesis import strategies as st

API_CLASSES = [c for c in hostile.GENERATORS if c not in hostile.CLI_ONLY]
SLOW_CLASSES = {"integrity", "obstacle_extreme", "generator"}
HEAVY_CLASSES = {"huge_list"}
"""Seconds per case (a million-element list to parse): two examples in CI."""


def check(worker: drivers.Worker, case: hostile.Case) -> None:
    """Run ``case`` and fail with its verdict unless it was accepted or refused cleanly, as
    expected."""
    found = worker.run(case)
    assert found["outcome"] not in drivers.FAILURES, (
        f"{found['outcome']}: {found['detail']}\ncase: {case.short()}"
    )
    assert "unexpected" not in found, f"{found['unexpected']}\ncase: {case.short()}"


@pytest.mark.parametrize("cls", [c for c in API_CLASSES if c not in SLOW_CLASSES | HEAVY_CLASSES])
@fuzz_settings()
@given(rng=st.randoms(use_true_random=False))
def test_api_refuses_cleanly_or_accepts(worker, cls, rng):
    check(worker, hostile.make_case(rng, cls, "api"))


@pytest.mark.parametrize("cls", sorted(SLOW_CLASSES))
@fuzz_settings(scale=1.5)
@given(rng=st.randoms(use_true_random=False))
def test_api_flies_hostile_worlds_truthfully(worker, cls, rng):
    check(worker, hostile.make_case(rng, cls, "api"))


@pytest.mark.parametrize("cls", sorted(HEAVY_CLASSES))
@fuzz_settings(scale=0.4)
@given(rng=st.randoms(use_true_random=False))
def test_api_refuses_huge_values_quickly(worker, cls, rng):
    check(worker, hostile.make_case(rng, cls, "api"))


@pytest.mark.slow
@DEEP_ONLY
@pytest.mark.parametrize("cls", API_CLASSES)
@fuzz_settings(scale=8)
@given(rng=st.randoms(use_true_random=False))
def test_api_many(worker, cls, rng):
    check(worker, hostile.make_case(rng, cls, "api"))
