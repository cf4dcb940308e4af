"""Figure workers end with the run: a main process killed outright (SIGKILL) takes its worker
and the worker's drawer with it, and no figure is written after it.

Each test starts a stand-in for ``quadfield run`` in a child process: it forks a FigureWorker,
hands it a run whose drawing is held (each drawer marks its pid in a folder and waits for a
release file, then draws the real figures), and reports the worker's pid. The test kills the
child, checks that both drawers are gone within a second (held, they would wait a minute),
releases the drawing and checks that the output folder stays empty.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="the figure worker forks on Linux only"
)

CHILD = textwrap.dedent(
    """
    import os, sys, time
    from pathlib import Path
    import numpy as np
    import quadfield
    from quadfield.sim.result import Result
    from quadfield.sim.signals import TRAJECTORY_COLUMNS
    from quadfield.viz import background, figures

    marks, out, portable = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3] == "1"
    if portable:  # no kernel death signal: only the worker's own checks remain
        background._kill_with_parent = lambda: False
    real = figures.draw_run_figures

    def held(result, out, indices=None, *, view_3d=False):
        (marks / str(os.getpid())).write_text("")
        deadline = time.monotonic() + 60.0
        while not (marks.parent / "release").exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        return real(result, out, indices, view_3d=view_3d)

    figures.draw_run_figures = held
    rows = np.zeros((50, len(TRAJECTORY_COLUMNS)))  # a straight path, no simulation needed
    rows[:, 0] = np.linspace(0.0, 5.0, 50)
    rows[:, 1:4] = np.linspace([0.0, 0.0, 7.0], [5.0, 5.0, 7.0], 50)
    rows[:, TRAJECTORY_COLUMNS.index("rho")] = 3.0
    result = Result(quadfield.load_scenario("report-sim2"), "model", rows, {})
    worker = background.FigureWorker()
    print(worker._proc.pid if worker._proc else -1, flush=True)
    worker.start_drawing(result, out)
    time.sleep(600)  # killed long before
    """
)


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, exited but not reaped, counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[-1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


def _wait(event, within_s: float) -> bool:
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        if event():
            return True
        time.sleep(0.01)
    return bool(event())


def _kill_run_while_drawing(tmp_path: Path, portable: bool) -> tuple[list[int], Path]:
    """Start the stand-in run, wait until both drawers hold, SIGKILL the run; returns the
    drawers' pids and the output folder."""
    marks, out = tmp_path / "marks", tmp_path / "out"
    marks.mkdir()
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(marks), str(out), "1" if portable else "0"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout is not None
        worker = int(child.stdout.readline())
        if worker < 0:
            pytest.skip("no forked worker here (one core)")
        assert _wait(lambda: len(list(marks.iterdir())) == 2, 120.0), "drawers never started"
        drawers = [int(p.name) for p in marks.iterdir()]
        assert worker in drawers
        assert all(_alive(pid) for pid in drawers)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    return drawers, out


@pytest.mark.parametrize("portable", [False, True], ids=["death-signal", "own-checks"])
def test_a_killed_run_takes_its_worker_and_drawer_along(tmp_path, portable):
    drawers, out = _kill_run_while_drawing(tmp_path, portable)
    # held, they would wait a minute: gone within a second means they followed the run
    assert _wait(lambda: not any(_alive(pid) for pid in drawers), 1.0), [
        pid for pid in drawers if _alive(pid)
    ]
    (tmp_path / "release").write_text("")  # were any left, it would draw now
    time.sleep(1.5)  # longer than drawing one figure takes: nothing may appear later
    written = sorted(p.name for p in out.iterdir()) if out.exists() else []
    assert [name for name in written if name.endswith(".png")] == []


def test_a_worker_whose_parent_is_gone_before_the_tie_leaves_at_once(tmp_path):
    """The race the getppid check closes: the parent ends between the fork and the request
    for the death signal. The forked process must leave without drawing anything."""
    from quadfield.viz import background

    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # a process whose parent is not the one it was told
        try:
            background.tie_to_parent(os.getppid() + 10_000_000)
            os.write(write_end, b"tied")  # must never run
        finally:
            os._exit(0)
    os.close(write_end)
    _, status = os.waitpid(pid, 0)
    with os.fdopen(read_end, "rb") as pipe:
        assert pipe.read() == b""
    assert os.WEXITSTATUS(status) == 1


def test_a_save_after_the_parent_is_gone_writes_nothing(tmp_path):
    """``figures.save`` renames nothing into place in a process whose parent has gone (the
    last check before a figure appears)."""
    from quadfield.viz import background, figures

    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:
        try:
            background._parent_pid = os.getppid() + 10_000_000  # as if re-parented
            try:
                figures.save(figures.new_figure(1.0, 1.0), tmp_path / "late.png", dpi=20)
                os.write(write_end, b"saved")
            except background.ParentGone:
                os.write(write_end, b"stopped")
        finally:
            os._exit(0)
    os.close(write_end)
    os.waitpid(pid, 0)
    with os.fdopen(read_end, "rb") as pipe:
        assert pipe.read() == b"stopped"
    assert list(tmp_path.iterdir()) == []  # neither the figure nor its temporary file
