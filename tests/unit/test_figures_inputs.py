"""Every public figure function refuses bad input with the project's InputError: ``where`` is
the function's name, the message one line. Bad arguments are generated per parameter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadfield
from quadfield.errors import InputError
from quadfield.sim.result import Result, ScanLog
from quadfield.sim.signals import TRAJECTORY_COLUMNS
from quadfield.viz import figures, outlines, view3d

N = len(TRAJECTORY_COLUMNS)


def _result(scans: bool = False) -> Result:
    rows = np.zeros((20, N))
    rows[:, 0] = np.linspace(0.0, 2.0, 20)
    rows[:, 1:4] = np.linspace([0.0, 0.0, 7.0], [5.0, 5.0, 7.0], 20)
    log = None
    if scans:
        dirs = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        log = ScanLog(rows[:, 0], np.zeros((20, 6)), np.full((20, 2), 2.0), dirs)
    return Result(quadfield.load_scenario("report-sim1"), "model", rows, {}, scans=log)


PLAIN, LASER = _result(), _result(scans=True)

NOT_A_RESULT = st.one_of(
    st.none(),
    st.integers(),
    st.floats(),
    st.text(max_size=5),
    st.just([]),
    st.just(()),
    st.just({}),
    st.lists(st.integers(), min_size=1, max_size=3),
    st.just([PLAIN, "x"]),
    st.just(np.zeros((3, N))),
    st.just(Result("not a scenario", "model", np.zeros((2, N)), {})),  # type: ignore[arg-type]
    st.just(Result(PLAIN.scenario, "model", np.zeros((2, 3)), {})),
    st.just(Result(PLAIN.scenario, "model", np.array([["a"] * N]), {})),
)
NOT_A_TITLE = st.one_of(st.integers(), st.floats(), st.just(b"bytes"), st.lists(st.text()))
NOT_STYLES = st.one_of(
    st.integers(),
    st.text(min_size=1),
    st.just({"color": "red"}),
    st.just([]),  # none for one result
    st.just([{"color": "red"}, {"color": "blue"}]),  # two for one result
    st.just([{"colour": "red"}]),  # not a line property
    st.just([{"color": "no such colour"}]),
    st.just([{"lw": "wide"}]),
    st.just([{"lw": 1, "linewidth": 2}]),
    st.just(["red"]),
)
NOT_A_TIME = st.one_of(
    st.just(math.nan),
    st.just(math.inf),
    st.just(-1.0),  # before the run
    st.just(2.5),  # after it
    st.just(1e300),
    st.text(max_size=3),
    st.just(True),
    st.just([1.0]),
)
NOT_TIMES = st.one_of(
    st.just([]),
    st.just(1.0),
    st.just("1.0"),
    st.just([0.5, math.nan]),
    st.just([0.5, 99.0]),
    st.just([None]),
)
NOT_A_BOOL = st.one_of(st.integers(), st.text(max_size=3), st.none(), st.floats())
NOT_A_PATH = st.one_of(st.integers(), st.none(), st.just(""), st.just(b"out"), st.just("a\0b"))


def assert_refused(function, *args, **kwargs) -> InputError:
    with pytest.raises(InputError) as caught:
        function(*args, **kwargs)
    err = caught.value
    assert err.where == function.__name__, (err.where, function.__name__)
    assert len(err.message.splitlines()) == 1 and len(err.message) < 500
    return err


PLOTS = [figures.plot_xy, figures.plot_xz_yz, figures.plot_outputs, view3d.plot_3d]


@settings(max_examples=40, deadline=None, derandomize=True)
@given(bad=NOT_A_RESULT, k=st.integers(0, len(PLOTS) - 1))
def test_plots_refuse_anything_but_results(bad, k):
    assert_refused(PLOTS[k], bad)


def test_an_empty_list_of_results_is_refused_by_name():
    err = assert_refused(figures.plot_xy, [])
    assert err.key == "results" and "empty" in err.problem


@settings(max_examples=40, deadline=None, derandomize=True)
@given(title=NOT_A_TITLE, styles=NOT_STYLES, k=st.integers(0, len(PLOTS) - 1))
def test_plots_refuse_bad_titles_and_styles(title, styles, k):
    assert assert_refused(PLOTS[k], PLAIN, title=title).key == "title"
    assert assert_refused(PLOTS[k], PLAIN, styles=styles).key.startswith("styles")


def test_good_styles_are_drawn():
    fig = figures.plot_xy([PLAIN, PLAIN], styles=[{"color": "k"}, {"color": "g", "lw": 3}])
    lines = [line for line in fig.axes[0].get_lines() if line.get_label().startswith("report")]
    assert [line.get_color() for line in lines] == ["k", "g"]
    assert lines[1].get_linewidth() == 3


@settings(max_examples=30, deadline=None, derandomize=True)
@given(bad=st.one_of(st.text(max_size=6), st.integers(), st.none()))
def test_plot_xy_refuses_an_unknown_legend_place(bad):
    if bad in ("best", "outside"):
        return
    assert assert_refused(figures.plot_xy, PLAIN, legend=bad).key == "legend"


@pytest.mark.parametrize("plot", [figures.plot_scans_xy, figures.plot_scan_polar])
def test_scan_figures_refuse_a_run_without_scans(plot):
    err = assert_refused(plot, PLAIN)
    assert "no laser scans" in err.problem


@settings(max_examples=30, deadline=None, derandomize=True)
@given(time=NOT_A_TIME, times=NOT_TIMES, rays=st.one_of(st.integers(max_value=0), st.floats()))
def test_scan_figures_refuse_times_outside_the_run(time, times, rays):
    assert assert_refused(figures.plot_scan_polar, LASER, time).key == "time_s"
    assert assert_refused(figures.plot_scans_xy, LASER, times).key.startswith("times_s")
    assert assert_refused(figures.plot_scans_xy, LASER, max_rays=rays).key == "max_rays"


@settings(max_examples=30, deadline=None, derandomize=True)
@given(bad=NOT_A_RESULT, flag=NOT_A_BOOL, out=NOT_A_PATH)
def test_run_figure_functions_refuse_bad_arguments(bad, flag, out, tmp_path_factory):
    assert_refused(figures.run_figures, bad)
    assert_refused(figures.plot_clearance, bad)
    assert assert_refused(figures.run_figures, PLAIN, view_3d=flag).key == "view_3d"
    assert assert_refused(figures.draw_run_figures, PLAIN, out).key == "out"
    folder = tmp_path_factory.mktemp("never")
    for indices in ([99], [-1], ["0"], "01", [True]):
        assert assert_refused(figures.draw_run_figures, PLAIN, folder, indices).key in (
            "indices",
            "indices[0]",
        )
    assert list(folder.iterdir()) == []  # refused before anything was drawn
    assert assert_refused(figures.share_figures, PLAIN, 0).key == "drawers"


@pytest.mark.parametrize(
    ("function", "args"),
    [
        (figures.new_figure, (0.0, 1.0)),
        (figures.new_figure, (math.nan, 1.0)),
        (figures.new_figure, (1e9, 1.0)),
        (figures.save, ("not a figure", "x.png")),
        (figures.save, (None, "x.png")),
        (figures.world_of, ([PLAIN],)),
        (figures.keep_min_span, ("not axes", 1.0)),
        (figures.projection_note, ((np.zeros(1), np.zeros((1, 3))), "xy")),
        (figures.projection_note, ((np.array([9]), np.zeros((1, 16))), "xy")),
        (figures.projection_note, ((np.zeros(0), np.zeros((0, 16))), "ab")),
        (figures.plane_obstacles, ("scenario", "xy")),
        (figures.plane_obstacles, (PLAIN.scenario, "zz")),
        (figures.needs_zoom, ([], "xy")),
        (figures.obstacle_region, (PLAIN.scenario, "view")),
        (figures.obstacle_sections, (None, PLAIN.scenario, "xy")),
        (figures.clip_convex, (np.zeros((3, 3)), np.zeros(2), np.ones(2))),
        (figures.leftover_temporaries, ("folder", "xy.png")),
        (figures.leftover_temporaries, ("folder", ["../x"])),
        (view3d.view_box, ([],)),
        (view3d.obstacle_surfaces, (7, np.zeros(16), np.zeros(3), np.ones(3))),
        (view3d.obstacle_surfaces, (0, np.zeros(3), np.zeros(3), np.ones(3))),
        (view3d.draw_3d, ("not axes", PLAIN)),
        (view3d.legend_3d, (None,)),
        (outlines.support_points, (9, np.zeros(16), np.eye(3))),
        (outlines.support_points, (0, np.zeros(5), np.eye(3))),
        (outlines.outline, (0, np.zeros(16), "ab")),
        (outlines.outline, (0, np.zeros(16), "xy", math.nan)),
    ],
)
def test_every_other_public_function_refuses_bad_arguments(function, args):
    assert_refused(function, *args)


def test_2d_axes_are_refused_where_3d_ones_are_needed():
    fig = figures.new_figure(2.0, 2.0)
    err = assert_refused(view3d.draw_3d, fig.subplots(), PLAIN)
    assert "3D" in err.problem


def test_save_refuses_a_bad_dpi(tmp_path):
    for dpi in (0, -3, 1.5, "high", True):
        assert (
            assert_refused(figures.save, figures.new_figure(1, 1), tmp_path / "a.png", dpi).key
            == "dpi"
        )
    assert list(tmp_path.iterdir()) == []
