"""Drawing a run's figures in other processes while the first one computes the run.

Importing matplotlib and drawing a run's figures costs about as much as loading, simulating
and writing a 60 s run. Where ``fork`` is safe (Linux) and there are two cores or more,
``quadfield run`` forks a worker first thing: it imports matplotlib and the figure code while
the main process imports the compiler, loads the scenario and simulates. Given the result, the
worker forks once more (the copy shares everything already imported) and the two draw
alternate figures side by side while the main process writes the CSV and JSON. Anywhere else,
or if a worker is lost, the figures are drawn in the main process: the files are the same.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
import sys
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from quadfield.sim.result import Result


def _draw_in_a_fork(result: Result, out: Path, indices: list[int]) -> tuple[int, int]:
    """Fork a drawer for the figures at ``indices``; returns (pid, read end of its pipe)."""
    from quadfield.viz.figures import draw_run_figures

    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the second drawer: its figures, answer as JSON, leave without cleanup
        os.close(read_end)
        answer: dict[str, Any]
        try:
            answer = {"ok": [str(p) for p in draw_run_figures(result, out, indices)]}
        except Exception as exc:
            answer = {"error": f"{type(exc).__name__}: {exc}"}
        with os.fdopen(write_end, "w") as pipe:
            json.dump(answer, pipe)
        os._exit(0)
    os.close(write_end)
    return pid, read_end


def _collect(pid: int, read_end: int) -> list[Path] | None:
    """The paths drawn by the forked drawer (None if it was lost); raises its error."""
    with os.fdopen(read_end) as pipe:
        text = pipe.read()
    os.waitpid(pid, 0)
    if not text:
        return None
    answer = json.loads(text)
    if "error" in answer:
        raise RuntimeError(answer["error"])
    return [Path(p) for p in answer["ok"]]


def _serve(conn: Connection) -> None:
    """Worker: import the figures, wait for one (result, folder), draw with a second drawer
    forked for about half of the panels, answer with the paths in ``run_figures`` order."""
    from quadfield.viz.figures import draw_run_figures, share_figures

    try:
        job = conn.recv()
    except EOFError:
        return
    if job is None:
        return
    result, out = job
    try:
        Path(out).mkdir(parents=True, exist_ok=True)
        mine, theirs = share_figures(result, 2)
        pid, read_end = _draw_in_a_fork(result, out, theirs)
        drawn = dict(zip(mine, draw_run_figures(result, out, mine), strict=True))
        theirs_drawn = _collect(pid, read_end)
        if theirs_drawn is None:  # the second drawer was lost: draw its share here
            theirs_drawn = draw_run_figures(result, out, theirs)
        drawn.update(zip(theirs, theirs_drawn, strict=True))
        conn.send(("ok", [drawn[i] for i in sorted(drawn)]))
    except RuntimeError as exc:  # the second drawer's error, already described
        conn.send(("error", str(exc)))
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
