"""The forked figure worker of `quadfield run` draws exactly what the main process would.

Nothing here waits a fixed time: a test waits for an event (a file written by a drawer, a byte
on a pipe, a process gone), polled with a deadline.
"""

import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import quadfield
from quadfield.viz import background
from quadfield.viz.figures import RUN_FIGURES, VIEW_3D_FIGURE, draw_run_figures


@pytest.fixture(scope="module")
def result():
    return quadfield.simulate(quadfield.load_scenario("report-sim2", ["duration_s=3"]))


def digests(folder, names=RUN_FIGURES):
    return {name: hashlib.sha256((folder / name).read_bytes()).hexdigest() for name in names}


def test_worker_draws_the_same_files_as_the_main_process(result, tmp_path):
    draw_run_figures(result, tmp_path / "here")
    worker = background.FigureWorker()
    worker.start_drawing(result, tmp_path / "there")
    paths = worker.finish()
    assert sorted(p.name for p in paths) == sorted(RUN_FIGURES)
    assert digests(tmp_path / "there") == digests(tmp_path / "here")


def test_worker_draws_the_3d_view_when_asked(result, tmp_path):
    names = (*RUN_FIGURES, VIEW_3D_FIGURE)
    draw_run_figures(result, tmp_path / "here", view_3d=True)
    worker = background.FigureWorker()
    worker.start_drawing(result, tmp_path / "there", view_3d=True)
    assert [p.name for p in worker.finish()] == list(names)
    assert digests(tmp_path / "there", names) == digests(tmp_path / "here", names)


def test_without_fork_the_main_process_draws(result, tmp_path, monkeypatch):
    monkeypatch.setattr(background.sys, "platform", "win32")
    worker = background.FigureWorker()
    assert worker._proc is None
    worker.start_drawing(result, tmp_path)
    assert sorted(p.name for p in worker.finish()) == sorted(RUN_FIGURES)


def test_close_stops_an_idle_worker():
    worker = background.FigureWorker()
    proc = worker._proc
    worker.close()
    if proc is not None:
        assert not proc.is_alive()


def test_a_failure_in_the_worker_is_raised(result, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    worker = background.FigureWorker()
    worker.start_drawing(result, blocker / "sub")  # cannot make a folder under a file
    with pytest.raises((RuntimeError, OSError)):
        worker.finish()


def test_figures_are_shared_by_cost_and_all_drawn_once(result):
    from quadfield.viz.figures import run_figures, share_figures

    figures = run_figures(result)
    mine, theirs = share_figures(result, 2)
    assert sorted(mine + theirs) == list(range(len(figures)))
    load = [sum(figures[i][2] for i in share) for share in (mine, theirs)]
    assert abs(load[0] - load[1]) <= max(f[2] for f in figures)
    assert share_figures(result, 1) == [list(range(len(figures)))]


def test_laser_runs_share_six_figures_and_the_worker_draws_them(tmp_path):
    laser = quadfield.simulate(
        quadfield.load_scenario("report-sim3", ["duration_s=2", "sensing=laser"])
    )
    worker = background.FigureWorker()
    worker.start_drawing(laser, tmp_path)
    names = [p.name for p in worker.finish()]
    assert names == [
        "xy.png",
        "xz_yz.png",
        "outputs.png",
        "scans.png",
        "scan_polar.png",
        "clearance.png",
    ]
    assert all((tmp_path / name).stat().st_size > 10_000 for name in names)


def test_a_lost_second_drawer_is_replaced_by_the_worker(result, tmp_path, monkeypatch):
    def lost_drawer(result, out, indices, view_3d=False):
        read_end, write_end = os.pipe()
        pid = os.fork()
        if pid == 0:
            os._exit(1)  # dies without an answer
        os.close(write_end)
        return pid, read_end

    monkeypatch.setattr(background, "_draw_in_a_fork", lost_drawer)
    draw_run_figures(result, tmp_path / "here")
    worker = background.FigureWorker()  # forked after the patch: its drawer is lost
    worker.start_drawing(result, tmp_path / "there")
    assert [p.name for p in worker.finish()] == list(RUN_FIGURES)
    assert digests(tmp_path / "there") == digests(tmp_path / "here")


def test_cli_reports_a_figure_failure_in_one_line_after_writing_the_data(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "xy.png").mkdir()  # a folder where a figure must go: saving it fails
    exe = Path(sys.executable).with_name("quadfield")
    proc = subprocess.run(
        [str(exe), "run", "report-sim2", "--out", str(out), "--force", "--set", "duration_s=1"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    # refused before the run (2: the folder holds something that is not an output) or failed
    # at the figure after writing the data (1): either way one line, no traceback
    assert proc.returncode in (1, 2)
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().startswith("error:") and len(proc.stderr.strip().splitlines()) == 1
    if proc.returncode == 1:
        assert (out / "trajectory.csv").stat().st_size > 0 and (out / "metrics.json").exists()
    assert sorted(p.name for p in out.iterdir() if "tmp" in p.name) == []  # no temporary left


def _within(deadline_s: float, event) -> bool:
    """Whether ``event()`` becomes true within ``deadline_s``, polled every 20 ms."""
    deadline = time.monotonic() + deadline_s
    while time.monotonic() < deadline:
        if event():
            return True
        time.sleep(0.02)
    return bool(event())


def _gone(pid: int, within_s: float) -> bool:
    """Whether process ``pid`` has exited (or is only a zombie) within ``within_s``."""

    def gone() -> bool:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
        except (FileNotFoundError, ProcessLookupError):
            return True
        return state == "Z"

    return _within(within_s, gone)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the worker forks on Linux")
def test_a_worker_never_outlives_a_main_process_that_leaves_abruptly():
    code = (
        "import os\n"
        "from quadfield.viz import background\n"
        "ready, tell = os.pipe()\n"
        "real = background._serve\n"
        "def serve(*args):\n"
        "    import quadfield.viz.figures  # what the worker loads before it waits for a job\n"
        "    os.write(tell, b'1')\n"
        "    real(*args)\n"
        "background._serve = serve\n"
        "w = background.FigureWorker()\n"
        "print(w._proc.pid if w._proc else -1, flush=True)\n"
        "if w._proc:\n"
        "    os.read(ready, 1)  # the worker is waiting for a job\n"
        "os._exit(130)\n"  # as the command does after an interrupt, without closing it
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    pid = int(proc.stdout.strip())
    if pid > 0:
        assert _gone(pid, 10.0)


class Drawers:
    """Stand-ins for ``draw_run_figures`` in the worker and its drawer: each writes its pid
    into ``marks`` on entry; a share holding an index of ``failing`` fails once both drawers
    have started, any other share is held until ``release()`` (deadline 60 s)."""

    def __init__(self, marks: Path, failing: set[int]) -> None:
        self.marks, self.failing = marks, failing
        marks.mkdir()

    def __call__(self, result, out, indices=None, *, view_3d=False):
        (self.marks / str(os.getpid())).write_text("")
        if indices is not None and self.failing & set(indices):
            assert _within(30.0, lambda: len(self.started()) >= 2)
            raise ValueError("this share cannot be drawn")
        _within(60.0, (self.marks.parent / "release").exists)
        return []

    def started(self) -> list[int]:
        """Pids of the stand-ins that have started."""
        return [int(p.name) for p in self.marks.iterdir()]

    def release(self) -> None:
        """Let every held stand-in return (any that was not stopped)."""
        (self.marks.parent / "release").write_text("")


def test_a_failing_worker_stops_its_drawer(result, tmp_path, monkeypatch):
    from quadfield.viz import figures

    mine, _ = figures.share_figures(result, 2)
    drawers = Drawers(tmp_path / "started", set(mine))
    monkeypatch.setattr(figures, "draw_run_figures", drawers)
    worker = background.FigureWorker()
    if worker._proc is None:
        pytest.skip("no forked worker here")
    worker_pid = worker._proc.pid
    try:
        worker.start_drawing(result, tmp_path)
        with pytest.raises(RuntimeError, match="cannot be drawn"):
            worker.finish()
        (drawer,) = set(drawers.started()) - {worker_pid}
        assert _gone(drawer, 10.0)  # stopped, not left drawing
    finally:
        drawers.release()
        worker.close()


class HalfWritten(Drawers):
    """Like ``Drawers``, but a held share is held half way through writing its first figure
    with ``figures.save``: its temporary file exists when the drawer is stopped."""

    def __call__(self, result, out, indices=None, *, view_3d=False):
        from quadfield.viz import figures

        if indices is not None and self.failing & set(indices):
            return super().__call__(result, out, indices, view_3d=view_3d)
        name = figures.run_figures(result)[indices[0]][0]
        fig = figures.new_figure(2.0, 2.0)

        def held(target, **options):
            target.write(b"\x89PNG half")
            target.flush()
            (self.marks / str(os.getpid())).write_text("")
            _within(60.0, (self.marks.parent / "release").exists)

        fig.savefig = held
        figures.save(fig, Path(out) / name)
        return []


def test_a_drawer_stopped_while_writing_leaves_no_temporary_file(result, tmp_path, monkeypatch):
    from quadfield.viz import figures

    mine, _ = figures.share_figures(result, 2)
    out = tmp_path / "out"
    drawers = HalfWritten(tmp_path / "started", set(mine))
    monkeypatch.setattr(figures, "draw_run_figures", drawers)
    worker = background.FigureWorker()
    if worker._proc is None:
        pytest.skip("no forked worker here")
    try:
        worker.start_drawing(result, out)
        with pytest.raises(RuntimeError, match="cannot be drawn"):
            worker.finish()
    finally:
        drawers.release()
        worker.close()
    assert len(drawers.started()) == 2  # the drawer was half way through its figure
    assert sorted(p.name for p in out.iterdir()) == []


def test_close_while_drawing_stops_worker_and_drawer(result, tmp_path, monkeypatch):
    from quadfield.viz import figures

    drawers = Drawers(tmp_path / "started", set())
    monkeypatch.setattr(figures, "draw_run_figures", drawers)
    worker = background.FigureWorker()
    if worker._proc is None:
        pytest.skip("no forked worker here")
    proc = worker._proc
    try:
        worker.start_drawing(result, tmp_path)
        assert _within(30.0, lambda: len(drawers.started()) == 2)  # both are drawing
        worker.close()
        assert not proc.is_alive()
        (drawer,) = set(drawers.started()) - {proc.pid}
        assert _gone(drawer, 10.0)
    finally:
        drawers.release()
    assert list(tmp_path.glob("*.png")) == []


def test_without_fork_a_failure_is_a_figure_error_too(result, tmp_path, monkeypatch):
    monkeypatch.setattr(background.sys, "platform", "win32")
    blocker = tmp_path / "file"
    blocker.write_text("")
    worker = background.FigureWorker()
    worker.start_drawing(result, blocker / "sub")
    with pytest.raises(background.FigureError, match=r"drawing the figures failed: \w+Error"):
        worker.finish()
