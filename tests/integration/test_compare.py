"""``quadfield compare``: one scenario on several plants, overlays and the largest deviations."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

import quadfield
from quadfield.analysis.paths import deviation
from quadfield.sim.result import Result


def _cli(*args: str) -> subprocess.CompletedProcess:
    script = Path(sys.executable).with_name("quadfield")
    return subprocess.run([str(script), *args], capture_output=True, text=True, timeout=300)


def test_compare_writes_overlays_and_the_deviations_it_prints(tmp_path):
    out = tmp_path / "cmp"
    proc = _cli("compare", "report-sim2", "--plants", "model,chain", "--out", str(out),
                "--set", "duration_s=5")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    table = json.loads((out / "comparison.json").read_text())
    assert table["reference"] == "model"
    # recomputed from the library: the chain flies the model's outputs (design §5.1)
    sc = quadfield.load_scenario("report-sim2", ["duration_s=5"])
    expected = deviation(quadfield.simulate(sc, "model"), quadfield.simulate(sc, "chain"))
    assert table["comparison"]["chain"]["position_m"] == expected["position_m"]
    assert expected["position_m"] < 1e-9
    assert f"{expected['position_m']:.3g}" in proc.stdout
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["plants"] == ["model", "chain"]
    assert {"xy.png", "xz_yz.png", "outputs.png", "metrics.json"} <= set(manifest["files"])


def test_compare_refuses_bad_plant_lists_in_one_line(tmp_path):
    for plants, words in (("model", "two plants or more"), ("model,model", "each once"),
                          ("model,gazebo", "unknown plant 'gazebo'")):  # fmt: skip
        proc = _cli("compare", "report-sim1", "--plants", plants, "--out", str(tmp_path / "x"))
        assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1, proc.stderr
        assert words in proc.stderr
        assert not (tmp_path / "x").exists()


def test_deviation_of_equal_infinities_is_zero_and_of_no_rows_nan():
    sc = quadfield.load_scenario("report-sim1", ["duration_s=0.1"])
    base = quadfield.simulate(sc)
    rows = base.rows.copy()
    rows[:, 18] = np.inf  # rho: no obstacle on both
    a = Result(scenario=sc, plant="model", rows=rows, metrics=base.metrics)
    shifted = rows.copy()
    shifted[:, 1] += 0.25
    b = Result(scenario=sc, plant="model", rows=shifted, metrics=base.metrics)
    gap = deviation(a, b)
    assert gap["rho"] == 0.0 and gap["x"] == 0.25 and gap["position_m"] == 0.25
    empty = Result(scenario=sc, plant="model", rows=rows[:0], metrics=base.metrics)
    assert all(math.isnan(v) for v in deviation(a, empty).values())
