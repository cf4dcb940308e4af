"""``Sweep.values`` and ``Sweep.scenario``: which values each run of a sweep file flies.

Independent truth: ``itertools.product`` over the grid lists (the last key fastest, as the
sweep format's docstring says), the draws recomputed from ``numpy.random.default_rng((seed,
i))`` (the format's own definition), and the bounds of each distribution as documented in
``sweep.spec.DISTRIBUTIONS``.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest

from quadfield.sweep.spec import Sweep, parse_sweep

GRID_K_A = [0.5, 1.0, 2.0]
GRID_K_R = [1.0, 4.0]
GRID_YAW = [0.0, 0.25, -0.5, 1.0]
RUNS = 5


def _raw(**extra: Any) -> dict[str, Any]:
    """A sweep table on report-sim1: a 3 x 2 x 4 grid and five draws of four kinds per point."""
    raw: dict[str, Any] = {
        "name": "spec-test",
        "base": "report-sim1",
        "seed": 11,
        "set": {"duration_s": 2.0},
        "grid": {"gains.k_a": GRID_K_A, "gains.k_r": GRID_K_R, "goal.yaw_rad": GRID_YAW},
        "random": {
            "runs": RUNS,
            "start.position_m.1": {"uniform": [-1.0, 1.0]},
            "gains.k_y": {"loguniform": [0.5, 8.0]},
            "laser.seed": {"integers": [3, 7]},
            "gains.k_psi": {"choice": [4.0, 8.0, 16.0]},
        },
    }
    raw.update(extra)
    return raw


def _sweep(**extra: Any) -> Sweep:
    return parse_sweep(_raw(**extra), "spec-test.toml")


def test_run_count_and_chunks() -> None:
    sweep = _sweep(output={"chunk_runs": 7})
    n = len(GRID_K_A) * len(GRID_K_R) * len(GRID_YAW) * RUNS
    assert sweep.n_runs == n == 120
    assert sweep.n_chunks == math.ceil(n / 7) == 18
    flat = [i for c in range(sweep.n_chunks) for i in sweep.chunk(c)]
    assert flat == list(range(n))
    assert len(sweep.chunk(sweep.n_chunks - 1)) == n - 7 * 17 == 1
    with pytest.raises(IndexError):
        sweep.values(n)
    with pytest.raises(IndexError):
        sweep.values(-1)


def test_grid_order_last_key_fastest() -> None:
    sweep = _sweep()
    points = list(itertools.product(GRID_K_A, GRID_K_R, GRID_YAW))
    for i in range(sweep.n_runs):
        v = sweep.values(i)
        assert (v["gains.k_a"], v["gains.k_r"], v["goal.yaw_rad"]) == points[i // RUNS], i
        assert list(v) == [
            "gains.k_a",
            "gains.k_r",
            "goal.yaw_rad",
            "start.position_m.1",
            "gains.k_y",
            "laser.seed",
            "gains.k_psi",
        ]
    # the first few runs by hand: draws 0..4 of point (0.5, 1.0, 0.0), then yaw moves first
    assert sweep.values(RUNS)["goal.yaw_rad"] == 0.25
    assert sweep.values(RUNS)["gains.k_r"] == 1.0
    assert sweep.values(4 * RUNS)["gains.k_r"] == 4.0
    assert sweep.values(4 * RUNS)["goal.yaw_rad"] == 0.0
    assert sweep.values(8 * RUNS)["gains.k_a"] == 1.0


def test_draws_follow_the_documented_generator() -> None:
    sweep = _sweep()
    for i in (0, 1, 17, 119):
        rng = np.random.default_rng((11, i))
        y = rng.uniform(-1.0, 1.0)
        k_y = math.exp(rng.uniform(math.log(0.5), math.log(8.0)))
        seed = int(rng.integers(3, 7))
        k_psi = [4.0, 8.0, 16.0][int(rng.integers(0, 3))]
        v = sweep.values(i)
        assert v["start.position_m.1"] == y
        assert v["gains.k_y"] == k_y
        assert v["laser.seed"] == seed and type(v["laser.seed"]) is int
        assert v["gains.k_psi"] == k_psi


@pytest.mark.parametrize("chunk_runs", [1, 3, 64, 65_536])
def test_draws_do_not_depend_on_chunk_runs(chunk_runs: int) -> None:
    reference = _sweep()
    other = _sweep(output={"chunk_runs": chunk_runs})
    assert other.chunk_runs == chunk_runs
    assert [other.values(i) for i in range(other.n_runs)] == [
        reference.values(i) for i in range(reference.n_runs)
    ]


def test_draws_change_with_the_seed_and_the_run() -> None:
    a, b = _sweep(), _sweep(seed=12)
    ys = [a.values(i)["start.position_m.1"] for i in range(a.n_runs)]
    assert len(set(ys)) == len(ys)  # every run its own draw
    assert [b.values(i)["start.position_m.1"] for i in range(b.n_runs)] != ys


def test_draws_within_bounds() -> None:
    sweep = _sweep(grid={}, random={**_raw()["random"], "runs": 4000})
    assert sweep.n_runs == 4000
    values = [sweep.values(i) for i in range(sweep.n_runs)]
    y = np.array([v["start.position_m.1"] for v in values])
    k_y = np.array([v["gains.k_y"] for v in values])
    seeds = [v["laser.seed"] for v in values]
    psi = [v["gains.k_psi"] for v in values]
    assert np.all((y >= -1.0) & (y < 1.0))
    assert np.all((k_y >= 0.5) & (k_y < 8.0 * (1 + 1e-15)))
    assert all(isinstance(s, int) for s in seeds)
    assert set(seeds) == {3, 4, 5, 6}  # integers in [low, high): 7 never drawn, 3 drawn
    assert set(psi) == {4.0, 8.0, 16.0}
    # log-uniform: the median of k_y near the geometric mean sqrt(0.5 * 8) = 2
    assert abs(np.median(k_y) - 2.0) < 0.15
    # uniform: mean near 0 (std of the mean 0.58 / sqrt(4000) ~ 0.009)
    assert abs(y.mean()) < 0.05


def test_integers_wide_range_within_bounds() -> None:
    random = {"runs": 500, "laser.seed": {"integers": [0, 4294967296]}}
    sweep = _sweep(grid={}, random=random)
    seeds = [sweep.values(i)["laser.seed"] for i in range(sweep.n_runs)]
    assert all(isinstance(s, int) and 0 <= s < 2**32 for s in seeds)
    assert max(seeds) > 2**31  # the upper half is reached: no 32-bit signed truncation


def test_normal_draws() -> None:
    random = {"runs": 2000, "start.position_m.0": {"normal": [0.3, 0.2]}}
    sweep = _sweep(grid={}, random=random)
    x = np.array([sweep.values(i)["start.position_m.0"] for i in range(sweep.n_runs)])
    assert abs(x.mean() - 0.3) < 0.03
    assert abs(x.std() - 0.2) < 0.02


def test_scenario_applies_the_values() -> None:
    sweep = _sweep()
    for i in (0, 33, 119):
        v = sweep.values(i)
        s = sweep.scenario(i)
        assert s.gains.k_a == v["gains.k_a"]
        assert s.gains.k_r == v["gains.k_r"]
        assert s.goal.yaw_rad == v["goal.yaw_rad"]
        assert s.start.position_m[1] == v["start.position_m.1"]
        assert s.start.position_m[0] == 0.0 and s.start.position_m[2] == 7.0  # base kept
        assert s.gains.k_y == v["gains.k_y"]
        assert s.laser.seed == v["laser.seed"]
        assert s.gains.k_psi == v["gains.k_psi"]
        assert s.duration_s == 2.0  # [set]
        assert s.name == f"spec-test-{i}"


def test_world_generator_runs_differ_by_seed() -> None:
    raw = {
        "name": "forest",
        "base": "report-sim1",
        "set": {"duration_s": 2.0},
        "world": {"generator": "poisson_forest", "density_per_m2": 0.1},
        "random": {"runs": 3, "world.seed": {"integers": [0, 1000]}},
    }
    sweep = parse_sweep(raw, "forest.toml")
    seeds = [sweep.values(i)["world.seed"] for i in range(3)]
    obstacles = [sweep.scenario(i).obstacles for i in range(3)]
    assert len(set(seeds)) == 3
    assert all(len(o) > 0 for o in obstacles)
    assert obstacles[0] != obstacles[1] != obstacles[2]
    assert sweep.scenario(1).obstacles == obstacles[1]  # the same run, the same forest
