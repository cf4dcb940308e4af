"""The hand-written corpus (tests/fuzz/corpus): every hostile scenario, preset, RotorPy world,
``--set`` line and ``world`` argument list, through the API and the command line, with the
outcome a file's ``# expect:`` line (or a world's ``ok_``/``bad_`` name) asks for."""

from __future__ import annotations

import drivers
import hostile
import pytest
from conftest import DEEP_ONLY
from test_fuzz_api import check

CASES = hostile.corpus_cases()
IN_PROCESS = drivers.in_process_cli()


def _id(case: hostile.Case) -> str:
    label = "".join(c if c.isalnum() or c in "._-" else "_" for c in case.label)[:40]
    return f"{case.cls}-{case.route}-{label}"


def _quick(case: hostile.Case) -> bool:
    """Through the API, or through an in-process command line: part of the CI run."""
    return case.route == "api" or IN_PROCESS


@pytest.mark.parametrize("case", [c for c in CASES if _quick(c)], ids=_id)
def test_corpus(worker, case):
    check(worker, case)


@pytest.mark.slow
@DEEP_ONLY
@pytest.mark.parametrize("case", [c for c in CASES if not _quick(c)], ids=_id)
def test_corpus_subprocess(worker, case):
    check(worker, case)


def test_corpus_is_complete():
    """Every kind of input has hand-written members."""
    classes = {c.cls for c in CASES}
    assert {
        "corpus_scenario",
        "corpus_preset",
        "corpus_rotorpy",
        "corpus_override",
        "corpus_world",
    } <= classes
    assert len(CASES) >= 150
