"""Regenerate ``report_golden.json``: outputs and main metrics of the report's runs.

Run from the repository root after a change that is *meant* to move the results::

    .venv/bin/python tests/golden/make_golden.py

then review the diff of ``tests/golden/report_golden.json`` and commit it with the change
that explains it. For each scenario of ``SCENARIOS`` on the ``model`` plant the file holds
``[x, y, z, psi]`` (m, m, m, rad) at the times ``TIMES_S`` and the metrics of ``METRICS``.
``test_report_golden.py`` imports ``golden_entry`` from here, so both read a run the same way.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import quadfield

SCENARIOS = ("report-sim1", "report-sim2", "report-sim3", "report-sim1-figures")
PLANT = "model"
TIMES_S = (5.0, 10.0, 20.0, 40.0, 60.0)
OUTPUTS = ("x", "y", "z", "psi")
METRICS = ("final_position_error_m", "min_clearance_m", "path_length_m", "time_to_goal_s")
GOLDEN_PATH = Path(__file__).with_name("report_golden.json")


def output_row(result: quadfield.Result, t_s: float) -> int:
    """Index of the stored row at time ``t_s`` (s), which must be an output step."""
    dt = result.scenario.output_dt_s
    index = round(t_s / dt)
    if abs(index * dt - t_s) > 1e-9 or abs(result.t[index] - t_s) > 1e-9:
        raise ValueError(f"t = {t_s} s is not an output step of {result.scenario.name}")
    return index


def golden_entry(result: quadfield.Result) -> dict[str, Any]:
    """``{"outputs": {"5": [x, y, z, psi], ...}, "metrics": {...}}`` of one run."""
    outputs = {}
    for t_s in TIMES_S:
        i = output_row(result, t_s)
        outputs[f"{t_s:g}"] = [float(result.signal(name)[i]) for name in OUTPUTS]
    return {"outputs": outputs, "metrics": {name: result.metrics[name] for name in METRICS}}


def generate() -> dict[str, Any]:
    """The whole golden file as a dict."""
    runs = {}
    for name in SCENARIOS:
        result = quadfield.simulate(quadfield.load_scenario(name), PLANT)
        if result.metrics["status"] != "completed":
            raise RuntimeError(f"{name}: status {result.metrics['status']}, not a golden run")
        runs[name] = golden_entry(result)
    return {
        "about": "quadfield golden outputs; regenerate with tests/golden/make_golden.py",
        "plant": PLANT,
        "outputs": list(OUTPUTS),
        "times_s": list(TIMES_S),
        "runs": runs,
    }


def main() -> None:
    GOLDEN_PATH.write_text(json.dumps(generate(), indent=2) + "\n")
    print(f"wrote {GOLDEN_PATH}")


if __name__ == "__main__":
    main()
