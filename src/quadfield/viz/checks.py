"""Checks of the arguments of the public figure functions, and how they show user text.

Every public function of ``quadfield.viz`` checks what it is given before it draws anything:
a wrong type, an empty list of results, a result without laser scans given to a scan figure,
a time outside the run or styles of the wrong length raise ``quadfield.errors.InputError``
whose ``where`` is the function's name and whose ``key`` is the argument's name, with the
problem in one line (the CLI's promise, kept by the API).

Names and titles are user text: every figure draws them as plain text (``plain_text``: no
mathtext, so ``$x^$`` or ``\\frac`` is drawn as typed) and shows them through ``shown``
(control characters escaped, long names cut).
"""

from __future__ import annotations

import contextlib
import functools
import math
import numbers
import os
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from quadfield.errors import InputError, printable
from quadfield.sim.result import Result
from quadfield.sim.signals import TRAJECTORY_COLUMNS

SHOWN_CHARS = 80
"""Longest name or title drawn in a figure (characters); longer ones are cut with "…"."""
PLAIN_TEXT: dict[Any, Any] = {"text.parse_math": False, "text.usetex": False}
"""The matplotlib settings every figure is built under: text is drawn as typed."""

F = TypeVar("F", bound=Callable[..., Any])


def shown(text: str, limit: int = SHOWN_CHARS) -> str:
    """``text`` as a figure shows it: on one line (control characters as escapes, see
    ``quadfield.errors.printable``), at most ``limit`` characters (cut with "…")."""
    line = printable(str(text))
    return line if len(line) <= limit else line[: limit - 1] + "…"


@contextlib.contextmanager
def plain_text_context() -> Iterator[None]:
    """Build figures inside this: every text made in it is drawn as typed (``PLAIN_TEXT``),
    and a glyph missing from the font is drawn as a box without a warning."""
    import matplotlib as mpl

    with mpl.rc_context(PLAIN_TEXT), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*[Gg]lyph .* missing", category=UserWarning)
        yield


def plain_text(function: F) -> F:
    """Decorate a figure function so that it builds its figure in ``plain_text_context``."""

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with plain_text_context():
            return function(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def _kind(value: Any) -> str:
    return type(value).__name__


def check_result(where: str, value: Any, key: str = "result", *, scans: bool = False) -> Result:
    """``value`` if it is a usable ``Result`` (rows (n, len(TRAJECTORY_COLUMNS)) of numbers,
    a scenario); with ``scans``, one that holds laser scans. Raises InputError otherwise."""
    if not isinstance(value, Result):
        raise InputError(where, key, f"expected a quadfield Result, got {_kind(value)}")
    rows = value.rows
    if (
        not isinstance(rows, np.ndarray)
        or rows.ndim != 2
        or rows.shape[1] != len(TRAJECTORY_COLUMNS)
    ):
        shape = getattr(rows, "shape", None)
        raise InputError(
            where,
            key,
            f"its rows must be an (n, {len(TRAJECTORY_COLUMNS)}) array, got shape {shape}",
        )
    if not np.issubdtype(rows.dtype, np.number):
        raise InputError(where, key, f"its rows must be numbers, got dtype {rows.dtype}")
    from quadfield.scenario.schema import Scenario

    if not isinstance(value.scenario, Scenario):
        raise InputError(
            where, key, f"its scenario must be a quadfield Scenario, got {_kind(value.scenario)}"
        )
    if scans and (value.scans is None or not len(value.scans.t)):
        raise InputError(
            where, key, "this result has no laser scans (sensing = 'exact'); run with a laser"
        )
    return value


def check_results(where: str, value: Any, key: str = "results") -> list[Result]:
    """``value`` (a Result or a non-empty sequence of Results) as a list; InputError else."""
    if isinstance(value, Result):
        return [check_result(where, value, key)]
    if isinstance(value, str | bytes) or not isinstance(value, Sequence):
        raise InputError(where, key, f"expected a Result or a list of Results, got {_kind(value)}")
    if not len(value):
        raise InputError(where, key, "is empty; give a Result or a non-empty list of Results")
    return [check_result(where, item, f"{key}[{n}]") for n, item in enumerate(value)]


def check_title(where: str, value: Any, key: str = "title") -> str | None:
    """``value`` if it is None or a string; InputError else."""
    if value is not None and not isinstance(value, str):
        raise InputError(where, key, f"expected a string or None, got {_kind(value)}")
    return value


def check_choice(where: str, key: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` if it is one of ``choices``; InputError else."""
    if not isinstance(value, str) or value not in choices:
        raise InputError(
            where, key, f"expected one of {', '.join(map(repr, choices))}, got {shown(repr(value))}"
        )
    return value


def check_bool(where: str, key: str, value: Any) -> bool:
    """``value`` if it is a bool (numpy's included); InputError else."""
    if not isinstance(value, bool | np.bool_):
        raise InputError(where, key, f"expected True or False, got {_kind(value)}")
    return bool(value)


def check_int(where: str, key: str, value: Any, low: int, high: int | None = None) -> int:
    """``value`` if it is an integer (not a bool) in [low, high]; InputError else."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise InputError(where, key, f"expected an integer, got {_kind(value)}")
    number = int(value)
    if number < low or (high is not None and number > high):
        bounds = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise InputError(where, key, f"must be {bounds}, got {shown(str(number))}")
    return number


def check_real(where: str, key: str, value: Any, *, positive: bool = False) -> float:
    """``value`` if it is a finite real number (not a bool; > 0 with ``positive``)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InputError(where, key, f"expected a number, got {_kind(value)}")
    number = float(value)
    if not math.isfinite(number) or (positive and number <= 0.0):
        raise InputError(
            where, key, f"must be {'positive and ' if positive else ''}finite, got {number!r}"
        )
    return number


def check_path(where: str, key: str, value: Any) -> Path:
    """``value`` (a str or os.PathLike, not empty) as a Path; InputError else."""
    if not isinstance(value, str | os.PathLike) or isinstance(value, bytes):
        raise InputError(where, key, f"expected a path (str or Path), got {_kind(value)}")
    text = os.fspath(value)
    if not isinstance(text, str) or not text or "\0" in text:
        raise InputError(where, key, "expected a non-empty path without NUL characters")
    return Path(text)


def check_time(where: str, key: str, value: Any, result: Result) -> float:
    """``value`` (s) if it is a finite number within the run ``result`` spans (its first to
    its last stored time); InputError else."""
    t = check_real(where, key, value)
    if not len(result.t):
        raise InputError(where, key, "the run stored no step, so no time lies within it")
    first, last = float(np.nanmin(result.t)), float(np.nanmax(result.t))
    slack = 1e-9 * max(1.0, abs(first), abs(last))
    if not first - slack <= t <= last + slack:
        raise InputError(
            where, key, f"{t:g} s is outside the run, which spans [{first:g}, {last:g}] s"
        )
    return t


def check_times(where: str, key: str, value: Any, result: Result) -> list[float] | None:
    """``value`` if it is None or a non-empty sequence of times within the run (s)."""
    if value is None:
        return None
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        raise InputError(where, key, f"expected a list of times (s) or None, got {_kind(value)}")
    if not len(value):
        raise InputError(where, key, "is empty; give at least one time (s) or None")
    return [check_time(where, f"{key}[{n}]", t, result) for n, t in enumerate(value)]


_LINE_KEYS_CACHE: set[str] = set()


def _line_properties() -> set[str]:
    if not _LINE_KEYS_CACHE:
        from matplotlib.lines import Line2D

        probe = Line2D([], [])
        _LINE_KEYS_CACHE.update(probe.properties())
        _LINE_KEYS_CACHE.update({"c", "ls", "lw", "ms", "mec", "mew", "mfc", "aa", "ds"})
    return _LINE_KEYS_CACHE


def check_styles(
    where: str, value: Any, count: int, key: str = "styles"
) -> list[dict[str, Any]] | None:
    """``value`` if it is None or one dict of line properties (matplotlib ``Line2D``
    keywords: color, ls, lw ...) per result (``count``); InputError else."""
    if value is None:
        return None
    if isinstance(value, str | bytes | Mapping) or not isinstance(value, Sequence):
        raise InputError(where, key, f"expected a list of dicts or None, got {_kind(value)}")
    if len(value) != count:
        raise InputError(where, key, f"expected one style per result ({count}), got {len(value)}")
    from matplotlib.lines import Line2D

    checked = []
    for n, style in enumerate(value):
        if not isinstance(style, Mapping) or not all(isinstance(k, str) for k in style):
            raise InputError(
                where, f"{key}[{n}]", f"expected a dict of line properties, got {_kind(style)}"
            )
        unknown = sorted(set(style) - _line_properties())
        if unknown:
            raise InputError(
                where, f"{key}[{n}]", f"unknown line properties: {shown(', '.join(unknown))}"
            )
        try:
            from matplotlib import cbook

            Line2D([], [], **cbook.normalize_kwargs(dict(style), Line2D))
        except Exception as exc:  # a value matplotlib refuses
            problem = shown(f"{type(exc).__name__}: {exc}", 300)
            raise InputError(where, f"{key}[{n}]", problem) from None
        checked.append(dict(style))
    return checked


def check_axes(where: str, value: Any, key: str = "ax", *, three_d: bool = False) -> Any:
    """``value`` if it is matplotlib Axes (3D ones with ``three_d``); InputError else."""
    from matplotlib.axes import Axes

    if not isinstance(value, Axes):
        raise InputError(where, key, f"expected matplotlib Axes, got {_kind(value)}")
    if three_d and getattr(value, "name", "") != "3d":
        raise InputError(where, key, "expected 3D axes (projection='3d')")
    return value


def check_plane(where: str, value: Any, key: str = "plane") -> str:
    """``value`` if it is "xy", "xz" or "yz"; InputError else."""
    return check_choice(where, key, value, ("xy", "xz", "yz"))


def check_scenario(where: str, value: Any, key: str = "scenario") -> Any:
    """``value`` if it is a quadfield Scenario; InputError else."""
    from quadfield.scenario.schema import Scenario

    if not isinstance(value, Scenario):
        raise InputError(where, key, f"expected a quadfield Scenario, got {_kind(value)}")
    return value


def check_array(where: str, key: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """``value`` as a float array of ``shape`` (None: any length there); InputError else."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(where, key, f"expected an array of numbers, got {_kind(value)}") from None
    if array.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(array.shape, shape, strict=True)
    ):
        wanted = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise InputError(where, key, f"expected shape {wanted}, got {array.shape}")
    return array


def check_world(where: str, value: Any, key: str = "world") -> tuple[np.ndarray, np.ndarray]:
    """``value`` if it is (kinds (n,), data (n, 16)) of known kinds; InputError else."""
    from quadfield.world.kinds import ROW, SPHERE

    if not isinstance(value, tuple | list) or len(value) != 2:
        raise InputError(where, key, f"expected (kinds, data), got {_kind(value)}")
    kinds = check_array(where, f"{key}[0]", value[0], (None,))
    data = check_array(where, f"{key}[1]", value[1], (len(kinds), ROW))
    if not np.all(np.isin(kinds, np.arange(SPHERE, 5))):
        raise InputError(where, f"{key}[0]", "holds an unknown obstacle kind")
    return kinds.astype(np.int64), data


def check_kind(where: str, value: Any, key: str = "kind") -> int:
    """``value`` if it is a known obstacle kind (``quadfield.world.kinds``); InputError else."""
    return check_int(where, key, value, 0, 4)
