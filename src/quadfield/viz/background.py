"""Drawing a run's figures in other processes while the first one computes the run.

Importing matplotlib and drawing a run's figures costs about as much as loading, simulating
and writing a 60 s run. Where ``fork`` is safe (Linux) and there are two cores or more,
``quadfield run`` forks a worker first thing: it imports matplotlib and the figure code while
the main process imports the compiler, loads the scenario and simulates. Given the result, the
worker forks once more (the copy shares everything already imported) and the two draw
alternate figures side by side while the main process writes the CSV and JSON. Anywhere else,
or if a worker is lost, the figures are drawn in the main process: the files are the same.

Worker and drawer live only as long as the process that forked them (``tie_to_parent``): on
Linux the kernel kills each of them the moment its parent ends (``PR_SET_PDEATHSIG``), however
it ends (SIGKILL included); everywhere, each also checks every ``POLL_S`` that its parent is
still the one that forked it, and ``figures.save`` checks once more before it renames a
figure into place, so a run that has ended never gets a figure written after it. (The death
signal follows the thread that forked: make the FigureWorker on the thread that lives as long
as the run, as ``quadfield run`` does on its main thread.)
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
import signal
import sys
import time
from collections.abc import Sequence
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from quadfield.sim.result import Result


class FigureError(RuntimeError):
    """Drawing a run's figures failed; the message says which error, in one line."""


class ParentGone(BaseException):
    """The process a worker or drawer draws for has ended: stop, write nothing more. (Not an
    ``Exception``: no error handler on the way may report it as a drawing failure.)"""


PR_SET_PDEATHSIG = 1
"""Linux ``prctl`` option: the signal a process gets when its parent ends."""
POLL_S = 0.05
"""How often (s) a worker or drawer checks that its parent is still there."""
_parent_pid: int | None = None
"""The process this one draws for, once ``tie_to_parent`` ran (None in the main process)."""


def _kill_with_parent() -> bool:
    """Ask the kernel to SIGKILL this process when its parent ends; whether it could (Linux
    only, through libc's ``prctl``)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)) == 0
    except (OSError, AttributeError, TypeError):
        return False


def parent_gone() -> bool:
    """Whether this is a worker or drawer whose parent has ended (it was re-parented)."""
    return _parent_pid is not None and os.getppid() != _parent_pid


def check_parent() -> None:
    """Raise ``ParentGone`` in a worker or drawer whose parent has ended; else nothing."""
    if parent_gone():
        raise ParentGone


def _on_poll(signum: int, frame: Any) -> None:
    if parent_gone():
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        raise ParentGone


def tie_to_parent(parent_pid: int) -> None:
    """Make this freshly forked process end with ``parent_pid``, the process that forked it:
    the kernel's death signal where there is one, a check right after (the parent may have
    ended between the fork and the request), then a check every ``POLL_S`` (``SIGALRM``)
    that raises ``ParentGone`` once the parent has gone."""
    global _parent_pid
    _parent_pid = parent_pid
    _kill_with_parent()
    if os.getppid() != parent_pid:  # gone before the request took hold
        os._exit(1)
    if hasattr(signal, "setitimer"):
        signal.signal(signal.SIGALRM, _on_poll)
        signal.setitimer(signal.ITIMER_REAL, POLL_S, POLL_S)


def _draw_in_a_fork(
    result: Result, out: Path, indices: list[int], view_3d: bool = False
) -> tuple[int, int] | None:
    """Fork a drawer for the figures at ``indices``; returns (pid, read end of its pipe), or
    None when no process can be forked (the caller then draws them itself)."""
    from quadfield.viz.figures import draw_run_figures

    read_end, write_end = os.pipe()
    worker = os.getpid()
    try:
        pid = os.fork()
    except OSError:
        os.close(read_end)
        os.close(write_end)
        return None
    if pid == 0:  # the second drawer: its figures, answer as JSON, leave without cleanup
        try:
            tie_to_parent(worker)
            os.close(read_end)
            answer: dict[str, Any]
            try:
                drawn = draw_run_figures(result, out, indices, view_3d=view_3d)
                answer = {"ok": [str(p) for p in drawn]}
            except Exception as exc:
                answer = {"error": f"{type(exc).__name__}: {exc}"}
            with os.fdopen(write_end, "w") as pipe:
                json.dump(answer, pipe)
        finally:  # whatever happened (an interrupt included), never unwind into the worker
            os._exit(0)
    os.close(write_end)
    return pid, read_end


def _collect(pid: int, read_end: int) -> list[Path] | None:
    """The paths drawn by the forked drawer (None if it was lost); raises its error."""
    with os.fdopen(read_end) as pipe:
        text = pipe.read()
    os.waitpid(pid, 0)
    try:
        answer = json.loads(text)
    except ValueError:  # nothing or half an answer: the drawer died
        return None
    if "error" in answer:
        raise FigureError(answer["error"])
    return [Path(p) for p in answer["ok"]]


STOP_GRACE_S = 2.0
"""How long (s) a drawer that was asked to stop may take to remove its temporary file and go
before it is killed."""


def _stop_drawer(
    pid: int, read_end: int, out: Path | None = None, names: Sequence[str] = ()
) -> None:
    """Stop a drawer whose answer is no longer wanted and reap it: SIGTERM first (it leaves
    through ``_leave``, so ``figures.save`` removes the temporary file it is writing), SIGKILL
    after ``STOP_GRACE_S``; then remove what a killed drawer may have left of the figures
    ``names`` in ``out``."""
    with contextlib.suppress(OSError):
        os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE_S
    try:
        while os.waitpid(pid, os.WNOHANG) == (0, 0):
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                break
            time.sleep(0.005)
    except OSError:  # already reaped, or never there
        pass
    with contextlib.suppress(OSError):
        os.close(read_end)
    if out is not None and names:
        from quadfield.viz.figures import leftover_temporaries

        for path in leftover_temporaries(out, names):
            with contextlib.suppress(OSError):
                path.unlink()


def _leave(signum: int, frame: Any) -> None:
    raise SystemExit(1)  # so that the worker's clean-up (stopping its drawer) runs


def _serve(conn: Connection, other_end: Connection, parent_pid: int) -> None:
    """Worker: tied to ``parent_pid`` (the main process, see ``tie_to_parent``), import the
    figures, wait for one (result, folder, view_3d), draw with a second drawer forked for
    about half of the drawing, answer with the paths in ``run_figures`` order. Leaves at once,
    writing nothing more, when the main process has gone."""
    try:
        tie_to_parent(parent_pid)
        _work(conn, other_end)
    except ParentGone:
        os._exit(1)  # nobody to answer, nothing to clean up for


def _work(conn: Connection, other_end: Connection) -> None:
    other_end.close()  # the main process's end: when it goes, ``recv`` sees the end of file
    signal.signal(signal.SIGTERM, _leave)
    from quadfield.viz.figures import draw_run_figures, run_figures, share_figures

    try:
        job = conn.recv()
    except EOFError:
        return
    if job is None:
        return
    result, out, view_3d = job
    drawer = None
    try:
        Path(out).mkdir(parents=True, exist_ok=True)
        mine, theirs = share_figures(result, 2, view_3d=view_3d)
        drawer = _draw_in_a_fork(result, out, theirs, view_3d)
        drawn = dict(zip(mine, draw_run_figures(result, out, mine, view_3d=view_3d), strict=True))
        theirs_drawn = None
        if drawer is not None:
            pid, read_end = drawer
            drawer = None  # collected below: nothing to stop any more
            theirs_drawn = _collect(pid, read_end)
        if theirs_drawn is None:  # no second drawer, or it was lost: draw its share here
            theirs_drawn = draw_run_figures(result, out, theirs, view_3d=view_3d)
        drawn.update(zip(theirs, theirs_drawn, strict=True))
        conn.send(("ok", [drawn[i] for i in sorted(drawn)]))
    except FigureError as exc:  # the second drawer's error, already described
        conn.send(("error", str(exc)))
    except Exception as exc:  # reported to the main process, which raises it
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        if drawer is not None:  # this worker failed or was stopped before collecting it
            names = [run_figures(result, view_3d=view_3d)[i][0] for i in theirs]
            _stop_drawer(*drawer, Path(out), names)


def _usable_cores() -> int:
    """Cores this process may run on (its affinity, where the platform tells)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class FigureWorker:
    """A forked worker that draws one run's figures (see the module docstring)."""

    def __init__(self) -> None:
        self._proc: Any = None
        self._conn: Connection | None = None
        self._job: tuple[Result, Path, bool] | None = None
        if not sys.platform.startswith("linux") or _usable_cores() < 2:
            return
        try:
            ctx = mp.get_context("fork")
            parent, child = ctx.Pipe()
            self._proc = ctx.Process(target=_serve, args=(child, parent, os.getpid()), daemon=True)
            self._proc.start()
            child.close()
            self._conn = parent
        except (OSError, ValueError):
            self._proc = None

    def start_drawing(self, result: Result, out: Path, *, view_3d: bool = False) -> None:
        """Hand ``result`` to the worker, which draws its figures into ``out`` meanwhile
        (``view_3d``: the 3D view too, see ``figures.run_figures``)."""
        self._job = (result, out, view_3d)
        if self._proc is not None and self._conn is not None:
            try:
                self._conn.send(self._job)
            except OSError:
                self._proc = None

    def finish(self) -> list[Path]:
        """Wait for the figures of ``start_drawing``; returns the paths written. Raises
        FigureError when they could not be drawn."""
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
                raise FigureError(f"drawing the figures failed: {payload}")
        from quadfield.viz.figures import draw_run_figures

        if self._job is None:
            raise RuntimeError("finish() before start_drawing()")
        result, out, view_3d = self._job
        try:
            return draw_run_figures(result, out, view_3d=view_3d)
        except Exception as exc:
            raise FigureError(f"drawing the figures failed: {type(exc).__name__}: {exc}") from exc

    def close(self) -> None:
        """Stop the worker (and its drawer) if it is still there: at once when it was drawing,
        else by telling it there is nothing to draw. Safe to call after ``finish``."""
        if self._proc is None:
            return
        if self._job is not None:
            self._proc.terminate()  # it stops its drawer on the way out
        elif self._conn is not None:
            with contextlib.suppress(OSError):
                self._conn.send(None)
        self._proc.join(timeout=5)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join()
        self._proc = None
