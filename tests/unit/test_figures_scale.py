"""Drawing scales with the world: outlines batched and thinned past a vertex budget (every
vertex still on the true outline), the 3D view limited to the obstacles nearest the path,
and a 10 000-sphere world's figures drawn in seconds.

Worlds are given to the figures as ``Result.world`` arrays beside a scenario without
obstacles, so no scenario of 10 000 obstacles is validated and no run is simulated.
"""

from __future__ import annotations

import re
import time

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection

import quadfield
from quadfield.sim.result import Result
from quadfield.sim.signals import TRAJECTORY_COLUMNS
from quadfield.viz import figures, view3d
from quadfield.viz.outlines import N_DIRECTIONS
from quadfield.world.kinds import ROW, SPHERE


def sphere_world(centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    data = np.zeros((len(centres), ROW))
    data[:, :3], data[:, 3] = centres, radii
    return np.full(len(centres), SPHERE, dtype=np.int64), data


def run_through(world, side: float) -> Result:
    scenario = quadfield.load_scenario(
        "report-sim1",
        ["obstacles=[]", "start.position_m=[0, 0, 7]", f"goal.position_m=[{side}, {side}, 7]"],
    )
    rows = np.zeros((50, len(TRAJECTORY_COLUMNS)))
    rows[:, 0] = np.linspace(0.0, 20.0, 50)
    rows[:, 1:4] = np.linspace([0.0, 0.0, 7.0], [side, side, 7.0], 50)
    return Result(scenario, "model", rows, {}, world=world)


def random_spheres(count: int, side: float, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = rng.uniform([5.0, 5.0, 2.0], [side - 5.0, side - 5.0, 12.0], (count, 3))
    return sphere_world(centres, rng.uniform(0.3, 1.0, count))


def outline_collections(fig) -> list[PolyCollection]:
    return [c for c in fig.axes[0].collections if isinstance(c, PolyCollection)]


def test_thinned_outlines_are_each_sphere_once_with_every_vertex_on_it():
    kinds, data = random_spheres(2000, 300.0)
    result = run_through((kinds, data), 300.0)
    fig = figures.plot_xy(result)
    collections = outline_collections(fig)
    assert len(collections) == 3  # obstacle, C-obstacle, influence: one collection each
    nav = result.scenario.navigation
    grows = (0.0, nav.radius_m, nav.radius_m + nav.rho_max_m)
    centres = {tuple(np.round(c, 6)): r for c, r in zip(data[:, :2], data[:, 3], strict=True)}
    for collection, grow in zip(collections, grows, strict=True):
        polygons = [path.vertices[:-1] for path in collection.get_paths()]  # closed: drop last
        assert len(polygons) == len(kinds)  # each sphere drawn once per style
        seen = set()
        for vertices in polygons:
            assert len(vertices) in (32, 64, 128, 256)  # a subset of the full outline
            assert len(vertices) < N_DIRECTIONS or grow > 0  # the budget thinned them
            centre = vertices.mean(axis=0)  # symmetric directions: the exact centre
            key = tuple(np.round(centre, 6))
            assert key in centres and key not in seen
            seen.add(key)
            np.testing.assert_allclose(
                np.linalg.norm(vertices - centre, axis=1), centres[key] + grow, rtol=1e-9
            )


def test_an_ordinary_world_keeps_every_outline_vertex():
    """Under the budget nothing changes: a sphere's outline has all its vertices."""
    sphere = quadfield.load_scenario("report-sim2")
    rows = np.zeros((10, len(TRAJECTORY_COLUMNS)))
    rows[:, 1:4] = np.linspace(sphere.start.position_m, sphere.goal.position_m, 10)
    result = Result(sphere, "model", rows, {})
    for collection in outline_collections(figures.plot_xy(result)):
        assert [len(p.vertices) - 1 for p in collection.get_paths()] == [N_DIRECTIONS]


def test_a_crowded_3d_view_draws_the_nearest_obstacles_and_says_so():
    kinds, data = random_spheres(999, 400.0)
    on_path = np.zeros((1, ROW))
    on_path[0, :4] = [200.0, 200.0, 7.0, 0.5]  # right on the path, last in the world
    kinds, data = np.append(kinds, SPHERE), np.concatenate([data, on_path])
    result = run_through((kinds, data), 400.0)
    fig = view3d.plot_3d(result)
    FigureCanvasAgg(fig).draw()  # a 3D collection's paths are its projected faces
    match = re.search(r"nearest (\d+) of 1000 obstacles drawn", fig.get_suptitle())
    assert match, fig.get_suptitle()
    drawn = int(match.group(1))
    (faces,) = [c for c in fig.axes[0].collections if c.get_gid() == "obstacles"]
    per_sphere = 12 * 24  # quads of one sphere's grid
    assert len(faces.get_paths()) == drawn * per_sphere <= view3d.MAX_3D_FACES
    low, high, _ = view3d.view_box(result)
    pieces = view3d.obstacle_surfaces(SPHERE, on_path[0], low, high)
    assert pieces  # the sphere on the path reaches into the view
    order = view3d._nearest_first([result], kinds, data, low, high)
    assert len(kinds) - 1 in order[:drawn]  # among the nearest: drawn, though last in the world


@pytest.mark.slow
def test_ten_thousand_spheres_draw_in_seconds(tmp_path):
    kinds, data = random_spheres(10_000, 600.0)
    result = run_through((kinds, data), 600.0)
    start = time.perf_counter()
    paths = figures.draw_run_figures(result, tmp_path, view_3d=True)
    took = time.perf_counter() - start
    assert [p.name for p in paths] == [*figures.RUN_FIGURES, figures.VIEW_3D_FIGURE]
    # target 10 s (benchmarks/draw.py, 7 s on a busy 2-core machine); three times that here,
    # for a machine running other tests beside it: before, about 6 minutes
    assert took < 30.0, took
