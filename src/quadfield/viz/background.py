"""Drawing a run's figures in a second process while the first one finishes the run.

Importing matplotlib and drawing three figures costs more than loading, simulating and
writing a 60 s run. Where ``fork`` is safe (Linux) and there are two cores or more, a worker
process is forked before the run: it imports matplotlib while the scenario loads and
simulates, then draws while the main process writes the CSV and JSON. Anywhere else, or if the
worker is lost, the figures are drawn in the main process: the output is the same.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import sys
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from quadfield.sim.result import Result


def _serve(conn: Connection) -> None:
    """Worker: import the figures, wait for one (result, folder), draw, answer."""
    from quadfield.viz.figures import draw_run_figures

    try:
        job = conn.recv()
    except EOFError:
        return
    if job is None:
        return
    try:
        conn.send(("ok", draw_run_figures(*job)))
    except Exception as exc:  # reported to the main process, which raises it
        conn.send(("error", f"{type(exc).__name__}: {exc}"))


class FigureWorker:
    """A forked worker that draws one run's figures (see the module docstring)."""

    def __init__(self) -> None:
        self._proc: Any = None
        self._conn: Connection | None = None
        self._job: tuple[Result, Path] | None = None
        if not sys.platform.startswith("linux") or (os.cpu_count() or 1) < 2:
            return
        try:
            ctx = mp.get_context("fork")
            parent, child = ctx.Pipe()
            self._proc = ctx.Process(target=_serve, args=(child,), daemon=True)
            self._proc.start()
            child.close()
            self._conn = parent
        except (OSError, ValueError):
            self._proc = None

    def start_drawing(self, result: Result, out: Path) -> None:
        """Hand ``result`` to the worker, which draws its figures into ``out`` meanwhile."""
        self._job = (result, out)
        if self._proc is not None and self._conn is not None:
            try:
                self._conn.send(self._job)
            except OSError:
                self._proc = None

    def finish(self) -> list[Path]:
        """Wait for the figures of ``start_drawing``; returns the paths written."""
        if self._proc is not None and self._conn is not None:
            try:
                status, payload = self._conn.recv()
            except (EOFError, OSError):
                status, payload = "lost", None
            self._proc.join()
            self._proc = None
            if status == "ok":
                return list(payload)
            if status == "error":
                raise RuntimeError(f"drawing the figures failed: {payload}")
        from quadfield.viz.figures import draw_run_figures

        if self._job is None:
            raise RuntimeError("finish() before start_drawing()")
        return draw_run_figures(*self._job)

    def close(self) -> None:
        """Stop the worker without drawing (when the run fails before it has a result)."""
        if self._proc is not None and self._conn is not None:
            with contextlib.suppress(OSError):
                self._conn.send(None)
            self._proc.join(timeout=5)
            self._proc = None
