"""Figures, read back: axis limits and titles from the returned Figures, PNGs from disk, the
3D view's surfaces against the exact signed distance, and what a failed write leaves."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.image import imread

import quadfield
from quadfield.viz import figures, view3d
from quadfield.viz.figures import MIN_SPAN, ZOOM_RATIO
from quadfield.viz.outlines import FAR_M
from quadfield.world.shapes import distance_to

EVERY_SHAPE = (
    'obstacles=[{type="box", center_m=[3, 5, 7], size_m=[1, 2, 3], yaw_rad=0.4},'
    ' {type="capsule", a_m=[6, 1, 6], b_m=[6, 3, 8], radius_m=0.4},'
    ' {type="cylinder", center_m=[1, 5, 7], radius_m=0.3, axis=[1, 1, 0], length_m=2},'
    ' {type="halfspace", point_m=[0, 0, 0], normal=[0, 0, 1]},'
    ' {type="halfspace", point_m=[0, 12, 0], normal=[0, -1, 0]},'
    ' {type="cylinder", center_m=[9, 3], radius_m=0.5},'
    ' {type="cylinder", center_m=[4, 9, 6], radius_m=0.4, axis=[1, 0, 1]},'
    ' {type="sphere", center_m=[5, 5, 9], radius_m=0.5}]'
)
"""One of each shape, an infinite cylinder that is vertical and one that is oblique."""


def simulate(name: str, *sets: str, plant: str = "model"):
    return quadfield.simulate(quadfield.load_scenario(name, list(sets)), plant)


@pytest.fixture(scope="module")
def sim1_pair():
    return [simulate("report-sim1-figures", plant=p) for p in ("model", "chain")]


@pytest.fixture(scope="module")
def sim3_violent():
    return simulate("report-sim3-figures")


@pytest.fixture(scope="module")
def laser():
    return simulate("report-sim3", 'sensing="laser"', "duration_s=30")


@pytest.fixture(scope="module")
def shapes():
    return simulate("report-sim1", "duration_s=2", EVERY_SHAPE)


def drawn(fig):
    """The figure after a full draw (limits, aspect and tick labels settled)."""
    FigureCanvasAgg(fig).draw()
    return fig


def panel(fig, ylabel):
    return next(ax for ax in fig.axes if ax.get_ylabel() == ylabel)


# --- time series ----------------------------------------------------------------------------


def test_numerical_noise_is_drawn_flat_without_an_offset(sim1_pair):
    z = np.concatenate([r.z for r in sim1_pair])
    assert 0 < np.ptp(z) < 1e-10  # the model's z wobbles by about 1e-12 m about 7 m
    fig = drawn(figures.plot_outputs(sim1_pair))
    ax = panel(fig, "z [m]")
    low, high = ax.get_ylim()
    assert high - low == pytest.approx(MIN_SPAN["m"])
    assert low < z.min() and z.max() < high
    assert abs(0.5 * (low + high) - 7.0) < 1e-9  # centred: the wobble is drawn flat
    for each in fig.axes:
        assert each.yaxis.get_major_formatter().get_offset() == ""
        labels = [t.get_text() for t in each.get_yticklabels() if t.get_text()]
        assert labels and not any("e" in t.lower() for t in labels), labels


def test_a_signal_that_moves_keeps_its_own_limits(sim1_pair):
    fig = drawn(figures.plot_outputs(sim1_pair))
    low, high = panel(fig, "x [m]").get_ylim()
    x = sim1_pair[0].x
    assert low <= x.min() and x.max() <= high and high - low > 7.0
    assert high - low < 1.2 * np.ptp(np.append(x, 7.0))  # the usual margins, nothing forced


def test_a_constant_angle_gets_the_angle_span():
    result = simulate("report-sim1", "goal.yaw_rad=0.0", "duration_s=5")
    assert np.ptp(result.psi) < 1e-6
    fig = drawn(figures.plot_outputs(result))
    low, high = panel(fig, "ψ [rad]").get_ylim()
    assert high - low == pytest.approx(MIN_SPAN["rad"])


# --- plane views ----------------------------------------------------------------------------


def test_a_path_that_dwarfs_the_obstacles_gets_a_zoomed_panel(sim3_violent):
    path = sim3_violent.position_m
    assert np.ptp(path[:, 0]) > 500  # the violent run flies hundreds of metres away
    fig = drawn(figures.plot_xy(sim3_violent))
    assert len(fig.axes) == 2
    whole, zoom = fig.axes
    (x0, x1), (y0, y1) = whole.get_xlim(), whole.get_ylim()
    assert x0 <= path[:, 0].min() and path[:, 0].max() <= x1
    assert y0 <= path[:, 1].min() and path[:, 1].max() <= y1
    (x0, x1), (y0, y1) = zoom.get_xlim(), zoom.get_ylim()
    scenario = sim3_violent.scenario
    reach = scenario.navigation.radius_m + scenario.navigation.rho_max_m
    for obstacle in scenario.obstacles:
        cx, cy = obstacle.center_m[:2]
        grown = obstacle.radius_m + reach
        assert x0 <= cx - grown and cx + grown <= x1 and y0 <= cy - grown and cy + grown <= y1
    for point in (scenario.start.position_m, scenario.goal.position_m):
        assert x0 <= point[0] <= x1 and y0 <= point[1] <= y1
    assert max(x1 - x0, y1 - y0) < np.ptp(path[:, 0]) / ZOOM_RATIO
    assert "obstacle region" in zoom.get_title()


def test_side_views_of_the_violent_run_are_zoomed_too(sim3_violent):
    fig = figures.plot_xz_yz(sim3_violent)
    assert len(fig.axes) == 4
    assert ["obstacle region" in ax.get_title() for ax in fig.axes] == [False, False, True, True]


def test_a_path_among_its_obstacles_is_not_zoomed(sim1_pair):
    assert len(figures.plot_xy(sim1_pair).axes) == 1
    assert len(figures.plot_xz_yz(sim1_pair).axes) == 2
    assert not figures.needs_zoom(sim1_pair, "xy")


def test_projected_obstacles_are_said_to_be(sim1_pair):
    """Sim 1's cylinder is vertical: seen from above, its outline is its section at any height;
    from the side it is a projection. Sim 2's sphere is a projection in every view."""
    xy = figures.plot_xy(sim1_pair)
    assert xy.axes[0].get_title() == ""
    side = figures.plot_xz_yz(sim1_pair)
    assert [ax.get_title() for ax in side.axes] == [
        "obstacles projected along y",
        "obstacles projected along x",
    ]
    sphere = simulate("report-sim2", "duration_s=1")
    assert figures.plot_xy(sphere).axes[0].get_title() == "obstacles projected along z"


def test_plane_views_far_from_the_origin_label_plain_numbers():
    far = simulate(
        "report-sim1",
        "start.position_m=[1000, 1000, 7]",
        "goal.position_m=[1000.02, 1000.01, 7]",
        "obstacles=[]",
        "duration_s=2",
    )
    for fig in (figures.plot_xy(far), figures.plot_xz_yz(far)):
        for ax in drawn(fig).axes:
            for axis in (ax.xaxis, ax.yaxis):
                assert axis.get_major_formatter().get_offset() == ""
            labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
            assert any(label.replace("−", "-").startswith("1000") for label in labels), labels


def test_cut_outlines_keep_what_lies_inside():
    square = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])
    cut = figures.clip_convex(square, np.array([0.0, -1.0]), np.array([5.0, 1.0]))
    assert sorted(map(tuple, np.round(cut, 12))) == [(0, -1), (0, 1), (2, -1), (2, 1)]
    assert len(figures.clip_convex(square, np.array([3.0, 3.0]), np.array([4.0, 4.0]))) == 0


# --- laser scans ----------------------------------------------------------------------------


def test_each_scan_has_its_colour_and_marks_the_vehicle(laser):
    times = [5.0, 10.0, 20.0, 29.0]
    fig = drawn(figures.plot_scans_xy(laser, times))
    ax = fig.axes[0]
    diamonds = [line for line in ax.get_lines() if line.get_marker() == "D"]
    assert len(diamonds) == len(times)
    colours = {line.get_color() for line in diamonds}
    assert len(colours) == len(times)
    assert not colours & {"tab:blue", "tab:red", "tab:green", "tab:orange"}
    for line, t in zip(diamonds, times, strict=True):
        i = int(np.argmin(np.abs(laser.scans.t - t)))
        np.testing.assert_allclose(
            [line.get_xdata()[0], line.get_ydata()[0]], laser.scans.pose[i, :2]
        )
    legend = ax.get_legend()
    box, frame = legend.get_window_extent(), ax.get_window_extent()
    assert box.x0 >= frame.x1  # outside the axes: it hides nothing
    assert box.x1 <= fig.bbox.x1  # and inside the figure
    labels = [t.get_text() for t in legend.get_texts()]
    assert [label for label in labels if label.startswith("scan at")] == [
        f"scan at {laser.scans.t[int(np.argmin(np.abs(laser.scans.t - t)))]:.1f} s" for t in times
    ]


def test_scan_polar_names_the_scenario(laser):
    fig = figures.plot_scan_polar(laser)
    assert fig.get_suptitle().startswith("report-sim3: ")


# --- saving ---------------------------------------------------------------------------------


def test_save_writes_a_png_that_reads_back(sim1_pair, tmp_path):
    fig = figures.plot_xy(sim1_pair)
    path = figures.save(fig, tmp_path / "xy.png", dpi=50)
    image = imread(path)
    width, height = fig.get_size_inches() * 50
    assert image.shape[:2] == (int(height), int(width))
    assert image[..., :3].std() > 0.05  # something is drawn
    assert sorted(p.name for p in tmp_path.iterdir()) == ["xy.png"]


def test_a_save_that_fails_half_written_leaves_no_temporary_file(sim1_pair, tmp_path):
    class DiskFullError(OSError):
        pass

    fig = figures.plot_xy(sim1_pair)

    def half_written(target, **options):  # writes part of the PNG, then the disk is full
        if isinstance(target, str | Path):
            Path(target).write_bytes(b"\x89PNG half")
        else:
            target.write(b"\x89PNG half")
        raise DiskFullError("no space left on device")

    fig.savefig = half_written
    with pytest.raises(DiskFullError):
        figures.save(fig, tmp_path / "xy.png")
    assert list(tmp_path.iterdir()) == []


def test_leftover_temporaries_finds_the_files_save_writes(sim1_pair, tmp_path):
    seen = []
    fig = figures.plot_xy(sim1_pair)

    def spy(target, **options):  # while writing: the folder holds only the temporary file
        seen.extend(tmp_path.iterdir())
        assert figures.leftover_temporaries(tmp_path, ["xy.png"]) == seen
        assert figures.leftover_temporaries(tmp_path, ["outputs.png"]) == []
        raise OSError("stop here")

    fig.savefig = spy
    with pytest.raises(OSError, match="stop here"):
        figures.save(fig, tmp_path / "xy.png")
    assert len(seen) == 1 and figures.leftover_temporaries(tmp_path, ["xy.png"]) == []


def test_a_save_that_cannot_rename_leaves_no_temporary_file(sim1_pair, tmp_path):
    (tmp_path / "xy.png").mkdir()  # a folder where the figure must go
    with pytest.raises((OSError, quadfield.InputError)):
        figures.save(figures.plot_xy(sim1_pair), tmp_path / "xy.png")
    assert [p.name for p in tmp_path.iterdir()] == ["xy.png"]
    assert (tmp_path / "xy.png").is_dir()


def test_every_run_figure_goes_through_save(laser, tmp_path, monkeypatch):
    seen = []
    real = figures.save
    monkeypatch.setattr(figures, "save", lambda fig, path: seen.append(path) or real(fig, path))
    paths = figures.draw_run_figures(laser, tmp_path, view_3d=True)
    assert seen == paths and len(paths) == 7
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)


# --- the 3D view ----------------------------------------------------------------------------


def _on_surface(kind, row, points):
    kinds, data = np.array([kind]), row[None, :]
    return np.array([distance_to(kinds, data, 0, *p)[0] for p in points])


def test_every_obstacle_is_drawn_on_its_surface(shapes):
    kinds, data = shapes.world
    low, high, cut = view3d.view_box(shapes)
    assert not cut
    for n, (kind, row) in enumerate(zip(kinds, data, strict=True)):
        pieces = view3d.obstacle_surfaces(int(kind), row, low, high)
        assert pieces, f"obstacle {n} drew nothing"
        points = np.concatenate([piece.points() for piece in pieces])
        assert len(points) >= 4
        np.testing.assert_allclose(_on_surface(kind, row, points), 0.0, atol=1e-9)
        extent = view3d.support_points(kind, row, np.concatenate([np.eye(3), -np.eye(3)]))
        if np.all(np.abs(extent) < 0.5 * FAR_M):  # bounded: wholly inside the view
            assert np.all(points >= low - 1e-9) and np.all(points <= high + 1e-9)
    fig = drawn(view3d.plot_3d(shapes))
    (obstacles,) = [c for c in fig.axes[0].collections if c.get_gid() == "obstacles"]
    faces = sum(
        len(view3d._faces(view3d.obstacle_surfaces(int(k), row, low, high)))
        for k, row in zip(kinds, data, strict=True)
    )
    assert len(obstacles.get_paths()) == faces  # every face of every obstacle, in one collection


def test_the_view_box_holds_the_path_obstacles_and_the_floor(shapes):
    low, high, _ = view3d.view_box(shapes)
    path = shapes.position_m
    assert np.all(path >= low) and np.all(path <= high)
    assert low[2] <= 0.0  # the floor (a half-space at z = 0) is taken in
    sphere = shapes.scenario.obstacles[-1]
    assert np.all(np.array(sphere.center_m) + sphere.radius_m <= high)


def test_a_violent_path_is_cut_at_the_obstacle_region(sim3_violent):
    low, high, cut = view3d.view_box(sim3_violent)
    assert cut and (high - low).max() < 60.0
    fig = view3d.plot_3d(sim3_violent)
    assert "path cut at the obstacle region" in fig.get_suptitle()
    path_line = next(
        line for line in fig.axes[0].get_lines() if line.get_label().startswith("report")
    )
    xs, _, _ = path_line.get_data_3d()
    shown = np.isfinite(xs)
    assert 0 < shown.sum() < len(xs)
    assert np.all(xs[shown] >= low[0]) and np.all(xs[shown] <= high[0])


def test_oblique_plane_is_cut_to_a_polygon_inside_the_box():
    low, high = np.zeros(3), np.ones(3)
    normal = np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0)
    polygon = view3d._plane_in_box(np.full(3, 0.5), normal, low, high)
    assert polygon is not None and len(polygon) == 6  # a hexagon through the cube's middle
    np.testing.assert_allclose((polygon - 0.5) @ normal, 0.0, atol=1e-12)
    assert view3d._plane_in_box(np.full(3, 5.0), normal, low, high) is None
