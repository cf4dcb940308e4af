"""The Monte Carlo report of a sweep's results folder: success rates, distributions, a gallery.

``write_report(DIR)`` reads the rows of a results folder (``sweep.store.read_results``, a
partial sweep too) and writes, in ``DIR/report/`` unless told otherwise, each file whole or
not at all (written beside, then renamed):

- ``summary.md``, ``summary.csv``: one line per grid point (every combination of the grid's
  values, in the sweep's run order; one line for all runs when there is no grid) and one
  overall line: runs, successes, the success rate with its 95 % Wilson score interval, the
  collided, trapped and other runs, the median time to goal (s) of the successes and the
  median minimum clearance (m) of the runs that measured one;
- ``distributions.png``: histograms of the time to goal (successes) and of the minimum
  clearance;
- ``heatmap.png`` (a grid of at least two keys): the success rate over two grid keys
  (``gains.k_a`` x ``gains.k_r`` when both are swept, else the first two), the others pooled;
- ``density.png`` (``world.density_per_m2`` swept): the success rate with its Wilson interval
  against the forest density, per grid value or per bin of random draws;
- ``gallery.png``: up to ``gallery`` trapped and collided runs, each flown again from its
  values (``Sweep.scenario``, ``simulate``) and drawn from above; a rerun must end as the
  sweep recorded (runs are deterministic), and its panel says so when it does not.

A run is a success when its status is ``completed`` and it reached the goal
(``time_to_goal_s`` not null). Every other run is collided, trapped or other (a completed run
that never reached the goal, a refused, singular, diverged, implausible or interrupted one).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadfield.errors import InputError

Z_95 = 1.959963984540054
"""The standard normal quantile of 0.975: a two-sided 95 % interval."""
REPORT_FOLDER = "report"
"""Where the report goes inside the results folder when no ``out`` is given."""
SUMMARY_MD = "summary.md"
SUMMARY_CSV = "summary.csv"
DISTRIBUTIONS_PNG = "distributions.png"
HEATMAP_PNG = "heatmap.png"
DENSITY_PNG = "density.png"
GALLERY_PNG = "gallery.png"
REPORT_FILES = (SUMMARY_MD, SUMMARY_CSV, DISTRIBUTIONS_PNG, HEATMAP_PNG, DENSITY_PNG, GALLERY_PNG)
"""Every file a report may hold; those a new report does not write are removed from ``out``."""
MAX_GALLERY = 36
"""The most runs one gallery draws."""
MAX_MD_POINTS = 500
"""The most grid points listed in summary.md (summary.csv lists all of them)."""
DENSITY_KEY = "world.density_per_m2"
PREFERRED_HEATMAP = ("gains.k_a", "gains.k_r")
SUMMARY_COLUMNS = (
    "runs", "successes", "success_rate", "success_lo", "success_hi", "collided", "trapped",
    "other", "median_time_to_goal_s", "median_min_clearance_m",
)  # fmt: skip
"""The counted columns of summary.csv (after one column per grid key): the success rate and
its 95 % Wilson interval as fractions in [0, 1], the medians in s and m (empty: no value)."""
NEEDED_COLUMNS = ("run", "status", "time_to_goal_s", "min_clearance_m")


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval (lo, hi) of a success probability after ``successes`` of
    ``n`` trials (fractions in [0, 1]; ``z`` the normal quantile, 1.96 for 95 %):

        centre = (p + z^2 / 2n) / (1 + z^2 / n),
        half   = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / 4n^2),   p = successes / n.

    ``n = 0`` gives (0, 1): nothing is known. InputError for counts that are not integers
    with 0 <= successes <= n, or a ``z`` that is not a positive finite number."""
    where = "wilson_interval"
    for key, value in (("successes", successes), ("n", n)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise InputError(where, key, f"must be an integer, got {type(value).__name__}")
    k, total = int(successes), int(n)
    if not 0 <= k <= total:
        raise InputError(where, "successes", f"must be in [0, n] = [0, {total}], got {k}")
    if isinstance(z, bool) or not isinstance(z, int | float) or not (math.isfinite(z) and z > 0):
        raise InputError(where, "z", f"must be a positive finite number, got {z!r}")
    if total == 0:
        return 0.0, 1.0
    p = k / total
    z2 = z * z
    denominator = 1.0 + z2 / total
    centre = (p + z2 / (2.0 * total)) / denominator
    half = z / denominator * math.sqrt(p * (1.0 - p) / total + z2 / (4.0 * total * total))
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == total else min(1.0, centre + half)
    return lo, hi


# ---------------------------------------------------------------------------------------------
# the rows


@dataclass(frozen=True)
class Outcomes:
    """The per-run columns a report needs, as numpy arrays in run order."""

    run: np.ndarray
    """(n,) int: run indices."""
    status: np.ndarray
    """(n,) object: status text."""
    time_to_goal_s: np.ndarray
    """(n,) float: s, NaN when never reached."""
    min_clearance_m: np.ndarray
    """(n,) float: m, NaN without obstacles (or refused)."""

    @property
    def success(self) -> np.ndarray:
        """(n,) bool: completed and reached the goal."""
        return (self.status == "completed") & np.isfinite(self.time_to_goal_s)


def outcomes_of(table: Any, where: str = "results") -> Outcomes:
    """The ``Outcomes`` of a results table (pyarrow, ``sweep.runner.results_schema``);
    InputError naming ``where`` when a needed column is missing."""
    names = set(table.column_names)
    missing = [c for c in NEEDED_COLUMNS if c not in names]
    if missing:
        raise InputError(where, None, f"results lack the column(s) {', '.join(missing)}")

    def column(name: str) -> np.ndarray:
        return np.asarray(table.column(name).to_numpy(zero_copy_only=False))

    status = np.array([s if isinstance(s, str) else "" for s in column("status")], dtype=object)
    return Outcomes(
        run=column("run").astype(np.int64),
        status=status,
        time_to_goal_s=np.asarray(column("time_to_goal_s"), dtype=float),
        min_clearance_m=np.asarray(column("min_clearance_m"), dtype=float),
    )


@dataclass(frozen=True)
class Tally:
    """The counts and medians of a set of runs (one line of the summary)."""

    runs: int
    successes: int
    collided: int
    trapped: int
    median_time_to_goal_s: float | None
    """s, of the successes; None without one."""
    median_min_clearance_m: float | None
    """m, of the runs that measured a clearance; None without one."""

    @property
    def other(self) -> int:
        """Runs neither successful, collided nor trapped."""
        return self.runs - self.successes - self.collided - self.trapped

    @property
    def rate(self) -> float | None:
        """successes / runs; None without runs."""
        return self.successes / self.runs if self.runs else None

    @property
    def interval(self) -> tuple[float, float]:
        """The 95 % Wilson interval of the success rate."""
        return wilson_interval(self.successes, self.runs)


def _median(values: np.ndarray) -> float | None:
    finite = values[np.isfinite(values)]
    return float(np.median(finite)) if len(finite) else None


def tally(outcomes: Outcomes, which: np.ndarray | None = None) -> Tally:
    """The ``Tally`` of the runs ``which`` (a boolean mask; None: all) of ``outcomes``."""
    mask = np.ones(len(outcomes.run), dtype=bool) if which is None else which
    success = outcomes.success & mask
    return Tally(
        runs=int(mask.sum()),
        successes=int(success.sum()),
        collided=int(((outcomes.status == "collided") & mask).sum()),
        trapped=int(((outcomes.status == "trapped") & mask).sum()),
        median_time_to_goal_s=_median(outcomes.time_to_goal_s[success]),
        median_min_clearance_m=_median(outcomes.min_clearance_m[mask]),
    )


def grid_indices(sweep: Any, runs: np.ndarray) -> np.ndarray:
    """(n, k) the index of each run's value along each of the sweep's ``k`` grid keys (file
    order), from its run index (run = point * runs_per_point + draw, the last key fastest)."""
    point = np.asarray(runs, dtype=np.int64) // sweep.runs_per_point
    out = np.zeros((len(point), len(sweep.grid)), dtype=np.int64)
    for j in range(len(sweep.grid) - 1, -1, -1):
        point, out[:, j] = np.divmod(point, len(sweep.grid[j][1]))
    return out


@dataclass(frozen=True)
class Summary:
    """A sweep's summary: one ``Tally`` per grid point (in run order) and the overall one."""

    keys: tuple[str, ...]
    """The grid keys."""
    points: tuple[tuple[tuple[Any, ...], Tally], ...]
    """(the point's values, one per key; its tally), every combination of the grid."""
    overall: Tally


def summarize(sweep: Any, outcomes: Outcomes) -> Summary:
    """The summary of ``outcomes`` over ``sweep``'s grid (every combination, runs not yet
    flown counted as none)."""
    keys = tuple(k for k, _ in sweep.grid)
    index = grid_indices(sweep, outcomes.run)
    flat = np.zeros(len(outcomes.run), dtype=np.int64)
    for j, (_, values) in enumerate(sweep.grid):
        flat = flat * len(values) + index[:, j]
    points = []
    ranges = [range(len(values)) for _, values in sweep.grid]
    for p, combo in enumerate(itertools.product(*ranges)):
        values = tuple(sweep.grid[j][1][c] for j, c in enumerate(combo))
        points.append((values, tally(outcomes, flat == p)))
    return Summary(keys, tuple(points), tally(outcomes))


# ---------------------------------------------------------------------------------------------
# text


def _cell(value: Any) -> Any:
    from quadfield.sweep.spec import cell

    return cell(value)


def _fmt(value: float | None, digits: int = 3) -> str:
    return "–" if value is None else f"{value:.{digits}g}"


def _percent(tally_: Tally) -> str:
    if tally_.rate is None:
        return "–"
    lo, hi = tally_.interval
    return f"{100 * tally_.rate:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def _md_escape(text: str) -> str:
    from quadfield.errors import printable

    return printable(text).replace("|", "\\|")


def summary_table(sweep: Any, summary: Summary) -> Any:
    """summary.csv as a pyarrow Table: one row per grid point then the overall row (its grid
    cells empty, ``point`` = "all"), columns ``point``, the grid keys, ``SUMMARY_COLUMNS``."""
    import pyarrow as pa

    from quadfield.sweep.runner import swept_types

    types = swept_types(sweep)
    rows = [(str(p), values, t) for p, (values, t) in enumerate(summary.points)]
    rows.append(("all", (None,) * len(summary.keys), summary.overall))
    columns: dict[str, Any] = {"point": pa.array([r[0] for r in rows], type=pa.string())}
    for j, key in enumerate(summary.keys):
        typ = types[key]
        cells: list[Any] = []
        for r in rows:
            v = r[1][j]
            if v is None:
                cells.append(None)
            elif typ == pa.string():
                cells.append(v if isinstance(v, str) else _cell(v))
            elif typ == pa.float64():
                cells.append(float(v))
            else:
                cells.append(v)
        columns[key] = pa.array(cells, type=typ)
    counts = {
        "runs": [r[2].runs for r in rows],
        "successes": [r[2].successes for r in rows],
        "success_rate": [r[2].rate for r in rows],
        "success_lo": [r[2].interval[0] for r in rows],
        "success_hi": [r[2].interval[1] for r in rows],
        "collided": [r[2].collided for r in rows],
        "trapped": [r[2].trapped for r in rows],
        "other": [r[2].other for r in rows],
        "median_time_to_goal_s": [r[2].median_time_to_goal_s for r in rows],
        "median_min_clearance_m": [r[2].median_min_clearance_m for r in rows],
    }
    for name in SUMMARY_COLUMNS:
        typ = (
            pa.int64()
            if name in ("runs", "successes", "collided", "trapped", "other")
            else pa.float64()
        )
        columns[name] = pa.array(counts[name], type=typ)
    return pa.table(columns)


def summary_markdown(
    sweep: Any, summary: Summary, outcomes: Outcomes, figures: Sequence[str], notes: Sequence[str]
) -> str:
    """summary.md: the sweep, the table of grid points with an overall line, the figures."""
    done = len(outcomes.run)
    lines = [f"# Sweep report: {_md_escape(sweep.name)}", ""]
    if sweep.description:
        lines += [_md_escape(sweep.description), ""]
    lines.append(
        f"Base: {_md_escape(sweep.base_label)}"
        + (f", plant {sweep.plant}" if sweep.plant else "")
        + f"; {done} of {sweep.n_runs} runs in the results"
        + (" (a partial sweep)." if done < sweep.n_runs else ".")
    )
    if sweep.grid:
        lines.append(
            "Grid: "
            + "; ".join(f"`{_md_escape(k)}` ({len(v)} values)" for k, v in sweep.grid)
            + f"; {sweep.runs_per_point} run(s) per grid point."
        )
    if sweep.draws:
        lines.append(
            "Random draws: "
            + "; ".join(
                f"`{_md_escape(d.key)}` {d.kind} {_md_escape(str(list(d.args)))[:80]}"
                for d in sweep.draws
            )
            + f" (seed {sweep.seed})."
        )
    if sweep.generator:
        lines.append(f"World generator: `{sweep.generator}`.")
    lines += [
        "",
        "A success is a run whose status is `completed` that reached the goal; the rate's "
        "interval is the 95 % Wilson score interval. Other: completed without reaching the "
        "goal, refused, singular, diverged, implausible or interrupted. Median time to goal "
        "(s) over the successes; median minimum clearance (m) over the runs that measured one.",
        "",
    ]
    head = [*(f"`{_md_escape(k)}`" for k in summary.keys)] or ["runs of"]
    head += ["runs", "successes", "success rate [95 % CI]", "collided", "trapped", "other",
             "median time to goal (s)", "median min clearance (m)"]  # fmt: skip
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))

    def row(label: list[str], t: Tally) -> str:
        cells = [
            *label,
            str(t.runs), str(t.successes), _percent(t), str(t.collided), str(t.trapped),
            str(t.other), _fmt(t.median_time_to_goal_s), _fmt(t.median_min_clearance_m),
        ]  # fmt: skip
        return "| " + " | ".join(cells) + " |"

    shown_points = summary.points if summary.keys else ()
    for values, t in shown_points[:MAX_MD_POINTS]:
        lines.append(row([_md_escape(str(_cell(v))) for v in values], t))
    label = ["**all**"] + [""] * (len(summary.keys) - 1) if summary.keys else ["**all**"]
    lines.append(row(label, summary.overall))
    if len(shown_points) > MAX_MD_POINTS:
        lines += ["", f"{len(shown_points) - MAX_MD_POINTS} more grid points in {SUMMARY_CSV}."]
    statuses: dict[str, int] = {}
    for s in outcomes.status:
        statuses[s or "(none)"] = statuses.get(s or "(none)", 0) + 1
    lines += ["", "Statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())) + "."]
    lines += ["", "## Figures", ""]
    lines += [f"- [{name}]({name})" for name in figures] or ["- none"]
    if notes:
        lines += ["", "## Notes", ""] + [f"- {_md_escape(n)}" for n in notes]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
# figures


def plot_distributions(outcomes: Outcomes, title: str) -> Any:
    """Histograms of the time to goal (s) of the successes and of the minimum clearance (m)."""
    from quadfield.viz.figures import new_figure

    fig = new_figure(11.0, 4.2)
    axes = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.14, top=0.84, wspace=0.22)
    panels = (
        (
            outcomes.time_to_goal_s[outcomes.success],
            "time to goal [s]",
            "successful runs",
            "tab:blue",
        ),
        (outcomes.min_clearance_m, "min clearance [m]", "runs with a clearance", "tab:green"),
    )
    for ax, (values, label, what, colour) in zip(axes, panels, strict=True):
        finite = values[np.isfinite(values)]
        if len(finite):
            bins = int(np.clip(np.ceil(np.sqrt(len(finite))), 1, 40))
            ax.hist(finite, bins=bins, color=colour, alpha=0.8, edgecolor="white")
            ax.axvline(float(np.median(finite)), color="0.2", ls="--", lw=1.0, label="median")
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, f"no {what}", ha="center", va="center", transform=ax.transAxes)
        if label.startswith("min clearance") and len(finite) and finite.min() <= 0:
            ax.axvline(0.0, color="tab:red", lw=1.0)
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        ax.set_title(f"{label.split(' [')[0]}: {len(finite)} {what}", fontsize=9)
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    return fig


def heatmap_keys(sweep: Any) -> tuple[int, int] | None:
    """The grid positions of the heatmap's keys (rows, columns): ``gains.k_a`` x
    ``gains.k_r`` when both are grid keys, else the first two; None for fewer than two."""
    keys = [k for k, _ in sweep.grid]
    if len(keys) < 2:
        return None
    if all(k in keys for k in PREFERRED_HEATMAP):
        return keys.index(PREFERRED_HEATMAP[0]), keys.index(PREFERRED_HEATMAP[1])
    return 0, 1


def plot_heatmap(sweep: Any, outcomes: Outcomes, axes_keys: tuple[int, int], title: str) -> Any:
    """Success rate over two grid keys (their positions ``axes_keys``), the other keys
    pooled; each cell annotated with its rate and counts."""
    from quadfield.viz.figures import new_figure

    a, b = axes_keys
    (key_a, values_a), (key_b, values_b) = sweep.grid[a], sweep.grid[b]
    index = grid_indices(sweep, outcomes.run)
    success = outcomes.success
    n = np.zeros((len(values_a), len(values_b)), dtype=np.int64)
    k = np.zeros_like(n)
    np.add.at(n, (index[:, a], index[:, b]), 1)
    np.add.at(k, (index[:, a], index[:, b]), success.astype(np.int64))
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(n > 0, k / np.maximum(n, 1), np.nan)
    width = float(np.clip(2.5 + 0.9 * len(values_b), 5.5, 20.0))
    height = float(np.clip(2.0 + 0.6 * len(values_a), 4.0, 20.0))
    fig = new_figure(width, height)
    ax = fig.subplots()
    image = ax.imshow(
        np.ma.masked_invalid(rate),
        origin="lower",
        cmap="viridis",
        vmin=0.0,
        vmax=1.0,
        aspect="auto",
    )
    colour_bar = fig.colorbar(image, ax=ax)
    colour_bar.set_label("success rate")
    if n.size <= 400:
        for i in range(len(values_a)):
            for j in range(len(values_b)):
                text = "no run" if n[i, j] == 0 else f"{rate[i, j]:.0%}\n{k[i, j]}/{n[i, j]}"
                light = n[i, j] > 0 and rate[i, j] < 0.6
                ax.text(j, i, text, ha="center", va="center", fontsize=8,
                        color="white" if light else "black")  # fmt: skip

    def ticks(values: Sequence[Any]) -> list[str]:
        return [str(_cell(v))[:12] for v in values]

    ax.set_xticks(range(len(values_b)), ticks(values_b), rotation=45 if len(values_b) > 8 else 0)
    ax.set_yticks(range(len(values_a)), ticks(values_a))
    ax.set_xlabel(key_b)
    ax.set_ylabel(key_a)
    pooled = [k_ for j, (k_, _) in enumerate(sweep.grid) if j not in (a, b)]
    note = f"; pooled over {', '.join(pooled)}" if pooled else ""
    ax.set_title(f"success rate per cell (successes / runs){note}", fontsize=9)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def density_bins(density: np.ndarray, bins: int | None = None) -> np.ndarray:
    """Edges (1/m^2) of equal-width bins over the drawn densities: ``bins`` of them, or about
    the square root of the number of runs (2 to 12)."""
    finite = density[np.isfinite(density)]
    if bins is None:
        bins = int(np.clip(round(math.sqrt(len(finite))), 2, 12))
    lo, hi = (float(finite.min()), float(finite.max())) if len(finite) else (0.0, 1.0)
    if hi <= lo:
        hi = lo + max(abs(lo) * 1e-6, 1e-12)
    return np.linspace(lo, hi, bins + 1)


def density_points(
    sweep: Any, table: Any, outcomes: Outcomes
) -> list[tuple[float, float, int, int]] | None:
    """(density (1/m^2), half width of its bin (1/m^2, 0 for a grid value), successes, runs)
    per grid value or bin of ``world.density_per_m2``; None when it is not swept."""
    keys = [k for k, _ in sweep.grid]
    success = outcomes.success
    out = []
    if DENSITY_KEY in keys:
        j = keys.index(DENSITY_KEY)
        index = grid_indices(sweep, outcomes.run)[:, j]
        for c, value in enumerate(sweep.grid[j][1]):
            mask = index == c
            if mask.any() and isinstance(value, int | float) and not isinstance(value, bool):
                out.append((float(value), 0.0, int(success[mask].sum()), int(mask.sum())))
        return out
    if DENSITY_KEY not in [d.key for d in sweep.draws] or DENSITY_KEY not in table.column_names:
        return None
    density = np.asarray(table.column(DENSITY_KEY).to_numpy(zero_copy_only=False), dtype=float)
    edges = density_bins(density)
    which = np.clip(np.searchsorted(edges, density, side="right") - 1, 0, len(edges) - 2)
    for b in range(len(edges) - 1):
        mask = (which == b) & np.isfinite(density)
        if mask.any():
            centre, half = 0.5 * (edges[b] + edges[b + 1]), 0.5 * (edges[b + 1] - edges[b])
            out.append((float(centre), float(half), int(success[mask].sum()), int(mask.sum())))
    return out


def plot_density(points: list[tuple[float, float, int, int]], binned: bool, title: str) -> Any:
    """Success rate with its 95 % Wilson interval against the forest density (1/m^2)."""
    from quadfield.viz.figures import new_figure

    fig = new_figure(7.0, 4.6)
    ax = fig.subplots()
    x = np.array([p[0] for p in points])
    xerr = np.array([p[1] for p in points])
    rate = np.array([p[2] / p[3] for p in points])
    bounds = np.array([wilson_interval(p[2], p[3]) for p in points]).reshape(-1, 2)
    yerr = np.vstack([rate - bounds[:, 0], bounds[:, 1] - rate])
    ax.errorbar(x, rate, yerr=yerr, xerr=xerr if binned else None, fmt="o-", color="tab:blue",
                ecolor="0.35", capsize=3, label="success rate (95 % Wilson interval)")  # fmt: skip
    for xi, ri, p in zip(x, rate, points, strict=True):
        ax.annotate(
            f"{p[2]}/{p[3]}", (xi, ri), textcoords="offset points", xytext=(4, 6), fontsize=7
        )
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("forest density [1/m²]")
    ax.set_ylabel("success rate")
    ax.set_title(
        "bins of the drawn densities" if binned else "per grid value, other keys pooled", fontsize=9
    )
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def pick_gallery(outcomes: Outcomes, count: int) -> list[int]:
    """Up to ``count`` run indices of trapped and collided runs, as balanced between the two
    kinds as they allow (half each; what one kind lacks goes to the other), spread evenly
    over each kind's runs in run order; trapped runs first, then collided."""
    kinds = [outcomes.run[outcomes.status == s] for s in ("trapped", "collided")]
    take = [0, 0]
    for _ in range(count):  # one at a time to the kind with fewer taken that has runs left
        open_ = [j for j in (0, 1) if take[j] < len(kinds[j])]
        if not open_:
            break
        j = min(open_, key=lambda j: take[j])
        take[j] += 1
    picked: list[int] = []
    for runs, n in zip(kinds, take, strict=True):
        if n:
            spots = np.unique(np.round(np.linspace(0, len(runs) - 1, n)).astype(np.int64))
            picked += [int(runs[s]) for s in spots]
    return picked


@dataclass(frozen=True)
class Rerun:
    """A gallery run flown again."""

    run: int
    recorded: str
    """The status the sweep recorded."""
    status: str | None
    """The rerun's status; None when it could not fly (``problem`` says why)."""
    values: dict[str, Any]
    result: Any | None
    problem: str | None = None

    @property
    def matches(self) -> bool:
        """Whether the rerun ended as recorded."""
        return self.status == self.recorded


def rerun(sweep: Any, run: int, recorded: str) -> Rerun:
    """Fly run ``run`` of ``sweep`` again from its values (``Sweep.scenario``, ``simulate`` on
    the sweep's plant)."""
    from quadfield.sim.simulation import simulate

    values = sweep.values(run)
    try:
        result = simulate(sweep.scenario(run), sweep.plant)
    except InputError as exc:
        return Rerun(run, recorded, None, values, None, exc.message)
    return Rerun(run, recorded, str(result.metrics["status"]), values, result)


def _values_text(values: dict[str, Any], limit: int = 3) -> str:
    parts = []
    for key, value in list(values.items())[:limit]:
        v = _cell(value)
        text = f"{v:.4g}" if isinstance(v, float) else str(v)
        parts.append(f"{key.rsplit('.', 1)[-1] if len(key) > 18 else key}={text[:14]}")
    if len(values) > limit:
        parts.append("…")
    return ", ".join(parts)


def _zoom_limits(
    scenario: Any, world: tuple[np.ndarray, np.ndarray], path: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """(low (2,), high (2,)) (m) of the obstacle region padded, when the path's x–y extent is
    more than ``figures.ZOOM_RATIO`` times the region's (a run that flew far away); else None."""
    from quadfield.viz.figures import ZOOM_RATIO, obstacle_region, plane_obstacles

    low, high = obstacle_region(scenario, plane_obstacles(scenario, "xy", world))
    finite = path[np.all(np.isfinite(path[:, :2]), axis=1), :2]
    if not len(finite):
        return None
    extent = float(np.max(finite.max(axis=0) - finite.min(axis=0)))
    region = float(np.max(high - low))
    if not extent > ZOOM_RATIO * region:
        return None
    pad = 0.1 * region
    return low - pad, high + pad


def plot_gallery(reruns: Sequence[Rerun], title: str) -> Any:
    """Top views (x–y, m) of the reruns: path, obstacles' outlines (C-obstacle dashed,
    influence dotted), start and goal; each titled with its run, status and swept values."""
    from quadfield.viz.checks import plain_text_context, shown
    from quadfield.viz.figures import _drawable, new_figure, obstacle_sections, world_of

    n = len(reruns)
    cols = min(3, n)
    rows = -(-n // cols)
    fig = new_figure(4.6 * cols, 4.4 * rows + 0.6)
    with plain_text_context():
        axes = np.asarray(fig.subplots(rows, cols, squeeze=False)).ravel()
        for ax, r in zip(axes, reruns, strict=False):
            heading = f"run {r.run}: {r.recorded}"
            if r.result is None:
                heading += f"\nrerun refused: {shown(r.problem or '', 60)}"
                ax.text(0.5, 0.5, "not flown", ha="center", va="center", transform=ax.transAxes)
            else:
                if not r.matches:
                    heading += f" (rerun: {r.status}, NOT as recorded)"
                res = r.result
                world = world_of(res)
                obstacle_sections(ax, res.scenario, "xy", world)
                path = _drawable(res.position_m)
                zoom = _zoom_limits(res.scenario, world, path)
                if zoom is not None:
                    heading += " (zoomed on the obstacles)"
                ax.plot(path[:, 0], path[:, 1], color="tab:blue", lw=1.4, label="path")
                start, goal = res.scenario.start.position_m, res.scenario.goal.position_m
                ax.plot(start[0], start[1], "o", color="tab:green", ms=6, label="start", zorder=6)
                ax.plot(goal[0], goal[1], "*", color="tab:orange", ms=11, label="goal", zorder=6)
                if zoom is None:
                    ax.set_aspect("equal", adjustable="datalim")
                else:
                    ax.set_xlim(zoom[0][0], zoom[1][0])
                    ax.set_ylim(zoom[0][1], zoom[1][1])
                    ax.set_aspect("equal", adjustable="box")
                ax.set_xlabel("x [m]")
                ax.set_ylabel("y [m]")
                ax.grid(True, alpha=0.3)
            if r.values:
                heading += "\n" + shown(_values_text(r.values), 70)
            ax.set_title(heading, fontsize=8, color="black" if r.matches else "tab:red")
        for ax in axes[n:]:
            ax.set_visible(False)
        axes[0].legend(fontsize=7, loc="best")
        fig.suptitle(title)
        fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------------------------
# the report


def _out_folder(folder: Path, out: str | Path | None) -> Path:
    target = folder / REPORT_FOLDER if out is None else Path(out)
    if target.exists() and not target.is_dir():
        raise InputError("--out", None, f"'{target}' is not a folder")
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("--out", None, f"cannot create '{target}': {exc.strerror}") from None
    return target


def _check_gallery(gallery: Any) -> int:
    if isinstance(gallery, bool) or not isinstance(gallery, int | np.integer):
        raise InputError("--gallery", None, f"must be an integer, got {type(gallery).__name__}")
    if not 0 <= int(gallery) <= MAX_GALLERY:
        raise InputError("--gallery", None, f"must be in [0, {MAX_GALLERY}], got {gallery}")
    return int(gallery)


def write_report(
    folder: str | Path,
    out: str | Path | None = None,
    *,
    gallery: int = 6,
    progress: Callable[[int, int], None] | None = None,
) -> list[Path]:
    """Write the Monte Carlo report of the results folder ``folder`` into ``out`` (None:
    ``folder/report/``), every file written beside and renamed into place: summary.md and
    summary.csv, distributions.png, heatmap.png (a grid of two keys or more), density.png
    (``world.density_per_m2`` swept) and gallery.png (up to ``gallery`` trapped and collided
    runs flown again; 0: none). Report files of an earlier report that this one does not
    write are removed from ``out``. ``progress(done, total)`` is called as the gallery's
    reruns finish. Returns the files written. A folder without results raises the
    ``InputError`` of ``sweep.store.read_results``."""
    from quadfield.sweep.store import atomic_write_bytes, read_results, write_table
    from quadfield.viz.figures import save

    count = _check_gallery(gallery)
    sweep, table = read_results(folder)
    outcomes = outcomes_of(table, str(folder))
    target = _out_folder(Path(folder), out)
    summary = summarize(sweep, outcomes)
    title = f"sweep {sweep.name}: {len(outcomes.run)} of {sweep.n_runs} runs"
    written: list[Path] = []
    notes: list[str] = []

    written.append(save(plot_distributions(outcomes, title), target / DISTRIBUTIONS_PNG))
    axes_keys = heatmap_keys(sweep)
    if axes_keys is not None:
        written.append(save(plot_heatmap(sweep, outcomes, axes_keys, title), target / HEATMAP_PNG))
    points = density_points(sweep, table, outcomes)
    if points:
        binned = DENSITY_KEY not in [k for k, _ in sweep.grid]
        written.append(save(plot_density(points, binned, title), target / DENSITY_PNG))
    picked = pick_gallery(outcomes, count) if count else []
    if picked:
        recorded = dict(zip(outcomes.run.tolist(), outcomes.status.tolist(), strict=True))
        reruns = []
        if progress is not None:
            progress(0, len(picked))
        for done, run in enumerate(picked, start=1):
            reruns.append(rerun(sweep, run, recorded[run]))
            if progress is not None:
                progress(done, len(picked))
        written.append(save(plot_gallery(reruns, title), target / GALLERY_PNG))
        matched = sum(r.matches for r in reruns)
        notes.append(f"gallery: {len(reruns)} runs flown again, {matched} ended as recorded")
        for r in reruns:
            if not r.matches:
                notes.append(
                    f"run {r.run}: recorded {r.recorded}, rerun {r.status or 'refused'}"
                    + (f" ({r.problem})" if r.problem else "")
                )
    elif count:
        notes.append("gallery: no trapped or collided run to draw")

    csv_path = target / SUMMARY_CSV
    write_table(csv_path, summary_table(sweep, summary), "csv")
    md_path = target / SUMMARY_MD
    names = [p.name for p in written]
    atomic_write_bytes(md_path, summary_markdown(sweep, summary, outcomes, names, notes).encode())
    written = [md_path, csv_path, *written]
    for name in REPORT_FILES:
        stale = target / name
        if stale not in written and stale.is_file():
            stale.unlink()
    return written


__all__ = [
    "Outcomes",
    "Summary",
    "Tally",
    "outcomes_of",
    "pick_gallery",
    "summarize",
    "tally",
    "wilson_interval",
    "write_report",
]
