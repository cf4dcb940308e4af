"""The result of a run: named signals (one row per output step) and design §8 metrics."""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadfield.sim.signals import TRAJECTORY_COLUMNS

_INDEX = {name: i for i, name in enumerate(TRAJECTORY_COLUMNS)}


@dataclass(frozen=True, eq=False)
class ScanLog:
    """Laser scans kept from a run (every ``keep_every``-th scan, see ``[laser] keep_scans``)."""

    t: np.ndarray
    """(k,) scan times (s)."""
    pose: np.ndarray
    """(k, 6) x, y, z (m), phi, theta, psi (rad) at each scan."""
    ranges: np.ndarray
    """(k, n_rays) measured ranges (m); inf where a ray returned nothing."""
    dirs_B: np.ndarray
    """(n_rays, 3) unit ray directions in the body frame."""

    def hits_W(self, i: int) -> np.ndarray:
        """(n_rays, 3) world positions (m) of scan ``i``'s returns (NaN where none)."""
        from quadfield.model.frames import rotation_WB

        R = np.asarray(rotation_WB(*self.pose[i, 3:6]))
        dirs_W = self.dirs_B @ R.T
        with np.errstate(invalid="ignore"):
            hits = self.pose[i, :3] + dirs_W * self.ranges[i][:, None]
        hits[~np.isfinite(self.ranges[i])] = np.nan
        return hits


@dataclass(frozen=True, eq=False)
class Result:
    """One run. Signals are attributes named as the trajectory columns (``result.t``,
    ``result.x`` ... ``result.rho``; see ``sim.signals.TRAJECTORY_COLUMNS`` for units), each a
    (n,) array over the output steps. ``metrics`` holds the design §8 names.
    """

    scenario: Any
    """The validated scenario (``quadfield.scenario.schema.Scenario``)."""
    plant: str
    """"model" or "chain"."""
    rows: np.ndarray
    """(n, len(TRAJECTORY_COLUMNS)) every stored signal, one row per output step."""
    metrics: dict[str, Any]
    """design §8 metrics (plus a few extras, see ``sim.metrics``)."""
    scans: ScanLog | None = None
    """The logged laser scans (decimated), None with exact sensing."""
    world: tuple[np.ndarray, np.ndarray] | None = None
    """The obstacles as flown: ``(kinds (n,), data (n, 16))`` (see ``quadfield.world.shapes``),
    so figures need not rebuild them; None when unknown."""

    def __getattr__(self, name: str) -> np.ndarray:
        index = _INDEX.get(name)
        if index is None:
            raise AttributeError(f"Result has no signal {name!r}; signals: {TRAJECTORY_COLUMNS}")
        return self.rows[:, index]

    def __dir__(self) -> list[str]:
        """The attributes, the signals among them (``result.x``, ``result.rho`` ...)."""
        return sorted({*super().__dir__(), *TRAJECTORY_COLUMNS})

    def signal(self, name: str) -> np.ndarray:
        """The signal ``name`` (a trajectory column) as an (n,) array in SI units;
        ``InputError`` for a name that is none."""
        if name not in _INDEX:
            from quadfield.errors import InputError

            raise InputError(
                "Result.signal", "name", f"no signal {name!r}; signals: {', '.join(_INDEX)}"
            )
        return self.rows[:, _INDEX[name]]

    @property
    def position_m(self) -> np.ndarray:
        """(n, 3) positions x, y, z in the world frame (m)."""
        return self.rows[:, 1:4]

    def to_csv(self, path: str | Path) -> Path:
        """Write the trajectory as CSV (header row, SI units), atomically. Returns the path."""
        header = ",".join(TRAJECTORY_COLUMNS)
        return atomic_write(
            Path(_path_text(path, "Result.to_csv")),
            lambda f: np.savetxt(
                f, self.rows, delimiter=",", header=header, comments="", fmt="%.10g"
            ),
        )

    def metrics_json(self) -> str:
        """The metrics as JSON text (non-finite numbers as null)."""
        return json.dumps(json_safe(self.metrics), indent=2) + "\n"

    def write_metrics(self, path: str | Path) -> Path:
        """Write ``metrics.json`` (SI units, design §8 names) atomically. Returns the path."""
        text = self.metrics_json()
        target = Path(_path_text(path, "Result.write_metrics"))
        return atomic_write(target, lambda f: f.write(text), binary=False)


def json_safe(value: Any) -> Any:
    """``value`` (any nesting of dicts, lists and tuples; numbers in SI units) with every
    non-finite float (inf, NaN) replaced by None, recursively."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def atomic_write(path: Path, write: Any, binary: bool = False) -> Path:
    """Write ``path`` through ``write(file)`` on a temporary file in the same folder, then
    rename: readers never see a half-written file. Returns the path. (SI units are the
    caller's business.) A symbolic link is followed (its target is written); a path that is
    a folder, a device, a FIFO or a socket is refused with ``InputError``, never replaced."""
    from quadfield.errors import InputError
    from quadfield.io.outputs import is_regular_target

    path = Path(_path_text(path, "atomic_write"))
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    if not is_regular_target(path):
        raise InputError(
            str(path),
            None,
            "is not a regular file (a folder, a device or a FIFO): give a file path",
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        with os.fdopen(fd, "wb" if binary else "w") as f:
            write(f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


MAX_CSV_BYTES = 4 * 2**30
"""Largest trajectory CSV ``read_csv`` reads (bytes): 10^7 rows of 25 columns fit."""


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a trajectory CSV written by ``Result.to_csv``: column name -> (n,) array (SI
    units). A path that is not a readable regular file, or text that is not such a CSV, is
    one ``InputError`` naming the file."""
    import io
    import warnings

    from quadfield.errors import InputError, read_text

    where = f"trajectory '{_path_text(path, 'read_csv')}'"
    text = read_text(path, where, what="trajectory CSV", max_bytes=MAX_CSV_BYTES)
    names = text.split("\n", 1)[0].strip().split(",")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # a header and no rows is a run too
            data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise InputError(where, None, f"not a trajectory CSV: {exc}") from None
    if data.shape[0] and data.shape[1] != len(names):
        raise InputError(
            where, None, f"{len(names)} names in the header but {data.shape[1]} columns"
        )
    data = data.reshape(-1, len(names))
    return {name: data[:, i] for i, name in enumerate(names)}


def _path_text(path: Any, where: str) -> str:
    """``path`` as text; InputError naming ``where`` when it is not a path."""
    if not isinstance(path, str | os.PathLike):
        from quadfield.errors import InputError

        raise InputError(where, "path", f"expected a file path, got {type(path).__name__}")
    return os.fspath(path) if isinstance(path, str) else str(Path(path))
