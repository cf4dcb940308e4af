"""Figures never break on a valid run: names with math characters are drawn as typed, and
axis limits stay finite for empty, one-row, NaN, inf and huge results and worlds.

Results are built directly from arrays (``Result(scenario, plant, rows, metrics)``), so any
signal can be given; every run figure and the 3D view are drawn in full (Agg) and read back.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text

import quadfield
from quadfield.sim.result import Result, ScanLog
from quadfield.sim.signals import TRAJECTORY_COLUMNS
from quadfield.viz import figures
from quadfield.viz.checks import shown
from quadfield.viz.figures import clip_convex_many

COLUMN = {name: i for i, name in enumerate(TRAJECTORY_COLUMNS)}
SETTINGS = settings(
    max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


def straight_rows(n: int, start=(0.0, 0.0, 7.0), goal=(10.0, 10.0, 7.0)) -> np.ndarray:
    rows = np.zeros((n, len(TRAJECTORY_COLUMNS)))
    rows[:, COLUMN["t"]] = np.linspace(0.0, 0.1 * max(n - 1, 0), n)
    rows[:, 1:4] = np.linspace(start, goal, n)
    rows[:, COLUMN["rho"]] = rows[:, COLUMN["rho_est"]] = 2.0
    return rows


def scans_for(rows: np.ndarray, n_rays: int = 16) -> ScanLog:
    k = max(1, len(rows))
    angle = np.linspace(0.0, 2.0 * math.pi, n_rays, endpoint=False)
    dirs = np.stack([np.cos(angle), np.sin(angle), np.zeros(n_rays)], axis=1)
    t = rows[:, COLUMN["t"]] if len(rows) else np.zeros(1)
    pose = np.zeros((k, 6))
    if len(rows):
        pose[:, :3] = rows[:, 1:4]
    return ScanLog(t=t, pose=pose, ranges=np.full((k, n_rays), 3.0), dirs_B=dirs)


@pytest.fixture(scope="module")
def scenario():
    return quadfield.load_scenario("report-sim1", ["duration_s=2"])


def every_figure(result: Result) -> list:
    """Every run figure of ``result`` and its 3D view, drawn in full."""
    drawn = []
    for _, plot, _ in figures.run_figures(result, view_3d=True):
        fig = plot(result)
        FigureCanvasAgg(fig).draw()
        drawn.append(fig)
    return drawn


def assert_finite_limits(fig) -> None:
    for ax in fig.axes:
        limits = [ax.get_xlim(), ax.get_ylim()]
        if hasattr(ax, "get_zlim"):
            limits.append(ax.get_zlim())
        for low, high in limits:
            assert math.isfinite(low) and math.isfinite(high) and low < high, limits


# --- names --------------------------------------------------------------------------------

PIECES = st.sampled_from([*list("$\\^_{}%#&~ ax\n\t\x00\x07\x1bρ"), "\\frac", "$$", "\\x"])
NASTY = st.lists(PIECES, min_size=1, max_size=30).map("".join) | st.text(
    min_size=200, max_size=2000
)


@pytest.mark.slow
@SETTINGS
@given(name=NASTY)
@example(name="$x^$")
@example(name="$$")
@example(name=r"\frac{a}{")
@example(name="a_b^c$")
@example(name="\x1b[31mred\x1b[0m")
def test_any_name_draws_every_figure_as_typed(name, scenario):
    rows = straight_rows(20)
    result = Result(
        scenario.model_copy(update={"name": name}), "model", rows, {}, scans=scans_for(rows)
    )
    drawn = every_figure(result)
    assert len(drawn) == 7
    for fig in drawn:
        titles = [t.get_text() for t in fig.findobj(Text)]
        assert any(shown(name) in text for text in titles), titles  # the name, as typed
        for text in fig.findobj(Text):
            assert "\n" not in shown(name)  # one line, however the name was written
            if "$" in text.get_text():
                assert not text.get_parse_math()  # drawn as typed, never as mathtext
        assert_finite_limits(fig)


# --- limits -------------------------------------------------------------------------------

VALUES = st.sampled_from([0.0, 1.0, -3.5, 1e6, -1e6, 1e300, -1e300, math.inf, -math.inf, math.nan])


@pytest.mark.slow
@SETTINGS
@given(
    n=st.integers(0, 4),
    fill=st.lists(VALUES, min_size=1, max_size=6),
    laser=st.booleans(),
)
@example(n=0, fill=[math.nan], laser=False)
@example(n=1, fill=[0.0], laser=True)
@example(n=3, fill=[math.inf], laser=True)
@example(n=3, fill=[math.nan], laser=True)
def test_any_signals_keep_every_limit_finite(n, fill, laser, scenario):
    """Rows of any size (empty included) filled with any mix of finite, huge, inf and NaN
    values (every column, the time too)."""
    rows = np.resize(np.array(fill, dtype=float), (n, len(TRAJECTORY_COLUMNS)))
    result = Result(scenario, "model", rows, {}, scans=scans_for(rows) if laser else None)
    for fig in every_figure(result):
        assert_finite_limits(fig)


@pytest.mark.slow
@pytest.mark.parametrize(
    "sets",
    [
        ["navigation.rho_max_m=1e6"],
        ['obstacles=[{type="sphere", center_m=[0, 0, -500010], radius_m=5e5}]'],
        ['obstacles=[{type="sphere", center_m=[1e6, 1e6, 7], radius_m=1}]'],
        ['obstacles=[{type="box", center_m=[0, 0, -1e6], size_m=[1e6, 1e6, 1e6]}]'],
        ['obstacles=[{type="capsule", a_m=[-1e6, 3.5, 7], b_m=[1e6, 3.5, 7], radius_m=0.5}]'],
        ["obstacles=[]", "goal.position_m=[0, 0, 7.01]"],
    ],
    ids=["rho-max", "huge-sphere", "far-sphere", "huge-box", "long-capsule", "zero-path"],
)
def test_huge_worlds_and_empty_paths_keep_limits_finite(sets):
    sc = quadfield.load_scenario("report-sim1", ["duration_s=2", *sets])
    for n in (0, 1, 30):
        rows = straight_rows(n, sc.start.position_m, sc.start.position_m if n == 1 else (3, 3, 7))
        rows[:, COLUMN["rho"]] = math.inf  # no obstacle in range
        for fig in every_figure(Result(sc, "model", rows, {}, scans=scans_for(rows))):
            assert_finite_limits(fig)


def test_rho_max_past_the_float_range_keeps_limits_finite(scenario):
    """1e308 (the original report): accepted or not by the scenario checks, the figures
    themselves stay finite, and the clearance panel names rho_max instead of squashing the
    signal under it."""
    navigation = scenario.navigation.model_copy(update={"rho_max_m": 1e308})
    sc = scenario.model_copy(update={"navigation": navigation})
    rows = straight_rows(30)
    result = Result(sc, "model", rows, {}, scans=scans_for(rows))
    for fig in every_figure(result):
        assert_finite_limits(fig)
    clearance = figures.plot_clearance(result)
    ax = clearance.axes[0]
    FigureCanvasAgg(clearance).draw()
    assert ax.get_ylim()[1] < 10.0  # the signal (2 m) fills the panel
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "ρ_max = 1e+308 m (above)" in labels


def test_an_inf_clearance_is_a_gap_not_a_limit(scenario):
    rows = straight_rows(40)
    rows[10:30, COLUMN["rho"]] = math.inf
    fig = figures.plot_outputs(Result(scenario, "model", rows, {}))
    FigureCanvasAgg(fig).draw()
    rho_ax = next(ax for ax in fig.axes if ax.get_ylabel() == "ρ [m]")
    _low, high = rho_ax.get_ylim()
    assert math.isfinite(high) and high < 5.0
    line = rho_ax.get_lines()[0]
    assert np.isnan(line.get_ydata()[10:30]).all() and (line.get_ydata()[:10] == 2.0).all()


# --- cutting outlines ---------------------------------------------------------------------


def _reference_clip(polygon: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman, one vertex at a time (the previous implementation)."""
    points = polygon
    for k in range(2):
        for bound, sign in ((low[k], 1.0), (high[k], -1.0)):
            if not len(points):
                return points.reshape(0, 2)
            inside = sign * (points[:, k] - bound) >= 0.0
            kept = []
            following = np.roll(points, -1, axis=0)
            for p, q, p_in, q_in in zip(
                points, following, inside, np.roll(inside, -1), strict=True
            ):
                if p_in:
                    kept.append(p)
                if p_in != q_in:
                    s = (bound - p[k]) / (q[k] - p[k])
                    kept.append(p + s * (q - p))
            points = np.array(kept).reshape(-1, 2)
    return points


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    sides=st.integers(3, 40),
    scale=st.sampled_from([0.5, 2.0, 20.0]),
)
def test_cutting_many_outlines_at_once_matches_one_at_a_time(seed, sides, scale):
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0.0, 2.0 * math.pi, (5, sides)), axis=1)
    polygons = rng.normal(size=(5, 1, 2)) + scale * np.stack(
        [np.cos(angles), np.sin(angles)], axis=-1
    )  # convex: points on a circle, in order
    low, high = np.array([-1.0, -0.5]), np.array([1.5, 1.0])
    cut, count = clip_convex_many(polygons, low, high)
    for polygon, got, c in zip(polygons, cut, count, strict=True):
        want = _reference_clip(polygon, low, high)
        assert c == len(want)
        np.testing.assert_allclose(got[:c], want, atol=1e-9)
        if c:
            assert np.all(got >= low - 1e-9) and np.all(got <= high + 1e-9)


def test_cutting_outlines_near_the_float_limit_stays_finite():
    huge = 1e308 * np.array([[[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]])
    cut, count = clip_convex_many(huge, np.array([0.0, 0.0]), np.array([1.0, 2.0]))
    assert count[0] == 4 and np.all(np.isfinite(cut))
    assert sorted(map(tuple, np.round(cut[0], 9))) == [(0, 0), (0, 2), (1, 0), (1, 2)]


def test_a_result_replaced_field_by_field_still_draws(scenario):
    """``dataclasses.replace`` on a run (another world, no world) keeps the figures drawable."""
    rows = straight_rows(10)
    base = Result(scenario, "model", rows, {})
    for world in (None, (np.zeros(0, dtype=np.int64), np.zeros((0, 16)))):
        for fig in every_figure(dataclasses.replace(base, world=world)):
            assert_finite_limits(fig)
