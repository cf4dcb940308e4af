"""The Monte Carlo report of a sweep: Wilson intervals, summary counts, figures, the gallery."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pytest

from quadfield.analysis.sweep_report import (
    Z_95,
    density_points,
    heatmap_keys,
    outcomes_of,
    pick_gallery,
    rerun,
    wilson_interval,
    write_report,
)
from quadfield.errors import InputError
from quadfield.sweep.runner import METRIC_COLUMNS, results_schema, run_sweep
from quadfield.sweep.spec import Sweep, load_sweep, parse_sweep
from quadfield.sweep.store import SweepFolder, read_results

PNG = b"\x89PNG\r\n\x1a\n"


# --- Wilson score interval -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [
        # 0/n: lo = 0, hi = z^2 / (n + z^2) = 3.841459 / 13.841459
        (0, 10, 0.0, 0.2775328),
        # n/n: lo = n / (n + z^2) = 10 / 13.841459, hi = 1
        (10, 10, 0.7224672, 1.0),
        # 5/10: centre 1/2, half = z / (1 + z^2/10) sqrt(1/40 + z^2/400) = 0.2634069
        (5, 10, 0.2365931, 0.7634069),
        # 1/3: centre (1/3 + z^2/6) / (1 + z^2/3) = 0.4269162, half = 0.3654242
        (1, 3, 0.0614919, 0.7923404),
    ],
)
def test_wilson_interval_hand_values(k: int, n: int, lo: float, hi: float) -> None:
    got = wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=2e-7)


@pytest.mark.parametrize(("k", "n"), [(0, 1), (3, 7), (17, 20), (250, 1000), (1, 2)])
def test_wilson_interval_solves_the_score_equation(k: int, n: int) -> None:
    # the interval's ends are the p where |k/n - p| = z sqrt(p (1 - p) / n): the roots of
    # (n + z^2) p^2 - (2k + z^2) p + k^2 / n = 0
    z2 = Z_95**2
    roots = np.sort(np.roots([n + z2, -(2 * k + z2), k * k / n]).real)
    assert wilson_interval(k, n) == pytest.approx(tuple(roots), abs=1e-12)


def test_wilson_interval_edges_and_refusals() -> None:
    assert wilson_interval(0, 0) == (0.0, 1.0)
    assert wilson_interval(3, 4, z=1.0)[1] < wilson_interval(3, 4)[1]  # a narrower level
    for k, n in ((-1, 3), (4, 3), (1.0, 3), (True, 3)):
        with pytest.raises(InputError):
            wilson_interval(k, n)  # type: ignore[arg-type]
    with pytest.raises(InputError):
        wilson_interval(1, 3, z=math.nan)


# --- summary counts on a synthetic results folder -------------------------------------------


def _forest_sweep(grid: dict, random: dict | None = None) -> Sweep:
    raw = {
        "name": "synthetic",
        "base": "report-sim1",
        "seed": 7,
        "grid": grid,
        "random": random or {"runs": 3},
        "world": {"generator": "poisson_forest"},
    }
    return parse_sweep(raw, "synthetic.toml")


# run: (status, time_to_goal_s, min_clearance_m); grid k_a [1, 2] x density [0.05, 0.1], 3 runs
ROWS = [
    ("completed", 10.0, 1.0), ("completed", 12.0, 2.0), ("collided", None, -0.1),   # 1, 0.05
    ("trapped", None, 0.5), ("trapped", None, 0.7), ("completed", None, 3.0),       # 1, 0.1
    ("completed", 8.0, 1.5), ("completed", 9.0, 1.6), ("completed", 11.0, 1.7),     # 2, 0.05
    ("refused", None, None), ("collided", 5.0, -0.2), ("trapped", None, 0.4),       # 2, 0.1
]  # fmt: skip


def _fake_folder(path: Path, sweep: Sweep, rows: list[tuple], runs: list[int]) -> Path:
    """A results folder (``SweepFolder``, one chunk, merged) holding ``rows`` as runs ``runs``:
    each row's status, time to goal and min clearance, its swept values, other metrics null."""
    schema = results_schema(sweep)
    records = []
    for i, (status, t_goal, clearance) in zip(runs, rows, strict=True):
        record = dict.fromkeys(schema.names)
        record.update(run=i, **sweep.values(i))
        record.update(status=status, time_to_goal_s=t_goal, min_clearance_m=clearance)
        record["collided"] = status == "collided"
        record["error"] = "refused by its values" if status == "refused" else None
        records.append(record)
    table = pa.Table.from_pylist(records, schema=schema)
    assert set(METRIC_COLUMNS) <= set(table.column_names)
    with SweepFolder(path, sweep, resume=False) as folder:
        folder.write_chunk(0, table, None)
        folder.merge({"complete": len(runs) == sweep.n_runs})
    return path


def _summary_rows(path: Path) -> list[dict]:
    return pacsv.read_csv(
        path, convert_options=pacsv.ConvertOptions(strings_can_be_null=True)
    ).to_pylist()


def test_synthetic_table_is_as_built(tmp_path: Path) -> None:
    sweep = _forest_sweep({"gains.k_a": [1.0, 2.0], "world.density_per_m2": [0.05, 0.1]})
    folder = _fake_folder(tmp_path / "sweep", sweep, ROWS, list(range(12)))
    _, table = read_results(folder)
    assert table.column("status").to_pylist() == [r[0] for r in ROWS]
    assert table.column("time_to_goal_s").to_pylist() == [r[1] for r in ROWS]
    assert table.column("min_clearance_m").to_pylist() == [r[2] for r in ROWS]
    assert table.column("gains.k_a").to_pylist() == [1.0] * 6 + [2.0] * 6


def test_summary_counts_per_grid_point(tmp_path: Path) -> None:
    sweep = _forest_sweep({"gains.k_a": [1.0, 2.0], "world.density_per_m2": [0.05, 0.1]})
    folder = _fake_folder(tmp_path / "sweep", sweep, ROWS, list(range(12)))
    files = write_report(folder, gallery=0)
    out = folder / "report"
    assert sorted(p.name for p in files) == sorted(
        ["summary.md", "summary.csv", "distributions.png", "heatmap.png", "density.png"]
    )
    for p in files:
        assert p.parent == out and p.stat().st_size > 0
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == PNG
    rows = _summary_rows(out / "summary.csv")
    assert [r["point"] for r in rows] == ["0", "1", "2", "3", "all"]
    assert [(r["gains.k_a"], r["world.density_per_m2"]) for r in rows] == [
        (1.0, 0.05), (1.0, 0.1), (2.0, 0.05), (2.0, 0.1), (None, None),
    ]  # fmt: skip
    counts = [(r["runs"], r["successes"], r["collided"], r["trapped"], r["other"]) for r in rows]
    # by hand from ROWS: a collided run that reached the goal (run 10) is no success; the
    # completed run that never reached it (run 5) and the refused one (run 9) are "other"
    assert counts == [
        (3, 2, 1, 0, 0),
        (3, 0, 0, 2, 1),
        (3, 3, 0, 0, 0),
        (3, 0, 1, 1, 1),
        (12, 5, 2, 3, 2),
    ]
    medians = [(r["median_time_to_goal_s"], r["median_min_clearance_m"]) for r in rows]
    assert medians == [
        (11.0, 1.0),
        (None, 0.7),
        (9.0, 1.6),
        (None, pytest.approx(0.1)),
        (10.0, 1.0),
    ]
    for r in rows:
        assert r["success_rate"] == pytest.approx(r["successes"] / r["runs"])
        assert (r["success_lo"], r["success_hi"]) == pytest.approx(
            wilson_interval(r["successes"], r["runs"])
        )
    # 2/3: centre (2/3 + z^2/6) / (1 + z^2/3) = 0.5730838, half 0.3654242 (by hand)
    assert (rows[0]["success_lo"], rows[0]["success_hi"]) == pytest.approx(
        (0.2076596, 0.9385081), abs=1e-6
    )
    text = (out / "summary.md").read_text()
    assert "| **all** |  | 12 | 5 | 41.7 % [" in text
    assert "| 1.0 | 0.1 | 3 | 0 | 0.0 % [0.0, 56.1] | 0 | 2 | 1 | – | 0.7 |" in text
    assert "12 of 12 runs" in text


def test_partial_sweep_counts_missing_points_as_empty(tmp_path: Path) -> None:
    sweep = _forest_sweep({"gains.k_a": [1.0, 2.0], "world.density_per_m2": [0.05, 0.1]})
    folder = _fake_folder(tmp_path / "sweep", sweep, ROWS[:4], [0, 1, 2, 3])
    write_report(folder, tmp_path / "elsewhere", gallery=0)
    rows = _summary_rows(tmp_path / "elsewhere" / "summary.csv")
    assert [r["runs"] for r in rows] == [3, 1, 0, 0, 4]
    assert [r["successes"] for r in rows] == [2, 0, 0, 0, 2]
    assert rows[2]["success_rate"] is None
    assert (rows[2]["success_lo"], rows[2]["success_hi"]) == (0.0, 1.0)
    assert (
        "4 of 12 runs in the results (a partial sweep)"
        in (tmp_path / "elsewhere" / "summary.md").read_text()
    )
    assert not (folder / "report").exists()


def test_no_grid_gives_one_line_and_no_heatmap(tmp_path: Path) -> None:
    sweep = _forest_sweep({}, {"runs": 4, "world.density_per_m2": {"uniform": [0.02, 0.2]}})
    statuses = [
        ("completed", 4.0, 1.0),
        ("collided", None, -0.5),
        ("trapped", None, 0.2),
        ("completed", 6.0, 0.8),
    ]
    folder = _fake_folder(tmp_path / "sweep", sweep, statuses, [0, 1, 2, 3])
    # an earlier report's heatmap is not left behind
    (folder / "report").mkdir()
    (folder / "report" / "heatmap.png").write_bytes(b"old")
    names = {p.name for p in write_report(folder, gallery=0)}
    assert names == {"summary.md", "summary.csv", "distributions.png", "density.png"}
    assert not (folder / "report" / "heatmap.png").exists()
    rows = _summary_rows(folder / "report" / "summary.csv")
    assert [r["point"] for r in rows] == ["0", "all"]
    assert [(r["runs"], r["successes"], r["collided"], r["trapped"]) for r in rows] == [
        (4, 2, 1, 1)
    ] * 2
    assert rows[1]["median_time_to_goal_s"] == 5.0


def test_density_bins_of_random_draws(tmp_path: Path) -> None:
    sweep = _forest_sweep({}, {"runs": 40, "world.density_per_m2": {"uniform": [0.02, 0.2]}})
    rows = [("completed", 5.0, 1.0) if i % 3 else ("trapped", None, 0.1) for i in range(40)]
    folder = _fake_folder(tmp_path / "sweep", sweep, rows, list(range(40)))
    _, table = read_results(folder)
    points = density_points(sweep, table, outcomes_of(table))
    assert points is not None
    assert len(points) == 6  # round(sqrt(40)) equal bins, none empty for these draws
    assert sum(p[3] for p in points) == 40 and sum(p[2] for p in points) == 26
    drawn = np.array([sweep.values(i)["world.density_per_m2"] for i in range(40)])
    half = points[0][1]
    assert half == pytest.approx((drawn.max() - drawn.min()) / 12)
    for centre, h, _, n in points:  # each bin holds the draws within it
        assert n == np.count_nonzero(np.abs(drawn - centre) <= h * (1 + 1e-9))


def test_heatmap_prefers_the_gains() -> None:
    sweep = _forest_sweep(
        {"navigation.rho_max_m": [2.0, 3.0], "gains.k_r": [1.0, 5.0], "gains.k_a": [1.0, 3.0]},
        {"runs": 1},
    )
    assert heatmap_keys(sweep) == (2, 1)
    assert heatmap_keys(_forest_sweep({"navigation.rho_max_m": [2.0], "gains.k_r": [1.0]})) == (
        0,
        1,
    )
    assert heatmap_keys(_forest_sweep({"gains.k_a": [1.0, 3.0]})) is None


def test_gallery_picks_balanced_kinds() -> None:
    def outcomes(statuses: list[str]):
        n = len(statuses)
        table = pa.table(
            {
                "run": pa.array(range(n), pa.int64()),
                "status": pa.array(statuses),
                "time_to_goal_s": pa.array([None] * n, pa.float64()),
                "min_clearance_m": pa.array([None] * n, pa.float64()),
            }
        )
        return outcomes_of(table)

    mixed = outcomes(["trapped"] * 5 + ["completed"] * 3 + ["collided"])
    assert pick_gallery(mixed, 4) == [0, 2, 4, 8]  # the one collided run, 3 trapped spread out
    assert pick_gallery(mixed, 2) == [0, 8]
    assert pick_gallery(mixed, 20) == [0, 1, 2, 3, 4, 8]
    assert pick_gallery(mixed, 0) == []
    even = outcomes(["collided", "trapped"] * 5)
    picked = pick_gallery(even, 6)
    assert picked == [1, 5, 9, 0, 4, 8]  # trapped first, then collided, each spread out
    assert (
        sum(even.status[picked] == "trapped") == 3 and sum(even.status[picked] == "collided") == 3
    )
    assert pick_gallery(outcomes(["completed"] * 4), 6) == []


def test_bad_input(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError) as err:
        write_report(tmp_path / "empty")
    assert "holds no sweep results" in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(InputError):
        write_report(tmp_path / "missing")
    sweep = _forest_sweep({"gains.k_a": [1.0, 2.0]})
    folder = _fake_folder(tmp_path / "sweep", sweep, ROWS[:2], [0, 1])
    with pytest.raises(InputError, match="--gallery"):
        write_report(folder, gallery=-1)
    (tmp_path / "a-file").write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        write_report(folder, tmp_path / "a-file", gallery=0)


# --- a small real sweep with its gallery ------------------------------------------------------

TRAP_SWEEP = """
name = "trap"
base = "report-sim1"
seed = 1
[set]
duration_s = 5.0
"limits.progress_window_s" = 1.0
"navigation.attraction" = "straight"
"navigation.circulation" = 0.0
[grid]
"gains.k_a" = [3.0, 30.0]
"gains.k_r" = [0.001, 5.0]
[random]
runs = 2
"gains.k_y" = { uniform = [2.0, 4.0] }
[world]
generator = "concave_trap"
"""


@pytest.mark.slow
def test_real_sweep_report_and_gallery_reruns(tmp_path: Path) -> None:
    source = tmp_path / "trap.toml"
    source.write_text(TRAP_SWEEP)
    sweep = load_sweep(source)
    assert sweep.n_runs == 8
    run_sweep(sweep, tmp_path / "out")
    _, table = read_results(tmp_path / "out")
    statuses = table.column("status").to_pylist()
    # the pocket traps the weak attraction; the strong one without repulsion hits the wall
    assert statuses[:4] == ["trapped"] * 4
    assert statuses[4:6] == ["collided"] * 2
    seen = []
    files = write_report(tmp_path / "out", gallery=4, progress=lambda d, t: seen.append((d, t)))
    names = {p.name for p in files}
    assert names == {"summary.md", "summary.csv", "distributions.png", "heatmap.png", "gallery.png"}
    assert all(p.is_file() and p.stat().st_size > 0 for p in files)
    assert (tmp_path / "out" / "report" / "gallery.png").read_bytes()[:8] == PNG
    assert seen == [(0, 4), (1, 4), (2, 4), (3, 4), (4, 4)]
    text = (tmp_path / "out" / "report" / "summary.md").read_text()
    assert "gallery: 4 runs flown again, 4 ended as recorded" in text
    # the gallery's runs, flown again here, end as the sweep recorded, with the same numbers
    outcomes = outcomes_of(table)
    picked = pick_gallery(outcomes, 4)
    assert sorted(statuses[i] for i in picked) == ["collided", "collided", "trapped", "trapped"]
    for i in picked:
        again = rerun(sweep, i, statuses[i])
        assert again.matches, (i, again.status, statuses[i])
        assert again.result is not None
        recorded = table.column("min_clearance_m")[i].as_py()
        assert again.result.metrics["min_clearance_m"] == pytest.approx(
            recorded, rel=1e-9, abs=1e-12
        )
