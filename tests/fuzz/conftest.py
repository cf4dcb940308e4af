"""Fuzz suite fixtures: hypothesis profiles and the worker process that runs the cases.

Profiles (pick one with ``QUADFIELD_FUZZ_PROFILE``; default ``ci``):

- ``ci``: a few examples per class, derandomized, no deadline (plain ``pytest``);
- ``deep``: many examples, random (a longer search on one's own machine).

The profiles apply only to this folder's tests (through ``fuzz_settings``), never to the rest
of the suite.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, settings

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import drivers  # noqa: E402

settings.register_profile(
    "ci",
    max_examples=5,
    derandomize=True,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: a failure is reported as found
    report_multiple_bugs=False,
    deadline=None,
    database=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.function_scoped_fixture,
        HealthCheck.data_too_large,
    ],
)
settings.register_profile(
    "deep",
    max_examples=200,
    deadline=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.function_scoped_fixture,
        HealthCheck.data_too_large,
    ],
)
PROFILE = os.environ.get("QUADFIELD_FUZZ_PROFILE", "ci")
DEEP_ONLY = pytest.mark.skipif(
    PROFILE != "deep",
    reason="the long fuzz runs: QUADFIELD_FUZZ_PROFILE=deep (or benchmarks/fuzz.py)",
)
"""Marks the fuzz tests that run only under the ``deep`` profile (minutes, not seconds)."""


def fuzz_settings(scale: float = 1.0) -> settings:
    """The chosen profile, its example count scaled by ``scale`` (at least 1)."""
    base = settings.get_profile(PROFILE)
    return settings(base, max_examples=max(1, round(base.max_examples * scale)))


@pytest.fixture(scope="session")
def worker() -> Iterator[drivers.Worker]:
    """One worker process for the session, warmed by a first flight (the loop loaded)."""
    pool = drivers.Worker(timeout_s=60.0)
    pool.warm()
    yield pool
    pool.close()
