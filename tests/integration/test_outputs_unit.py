"""A command's output folder is one unit: the previous outputs whole, or the new ones whole.

Kills at random instants, a file-size limit, two writers at once, Ctrl-C, and write failures
(a full device, a closed standard output, a device or FIFO given as a file).
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import quadfield
from quadfield.errors import InputError
from quadfield.io.outputs import MANIFEST, OutputFolder, staging_prefix

FIGURES = ("xy.png", "xz_yz.png", "outputs.png")


def _command() -> list[str]:
    script = Path(sys.executable).with_name("quadfield")
    return [str(script)] if script.exists() else [sys.executable, "-m", "quadfield.cli"]


def _env() -> dict[str, str]:
    return {**os.environ, "MPLBACKEND": "Agg"}


def start(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [*_command(), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
        **kwargs,
    )


def cli(*args: str, timeout: float = 180, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*_command(), *args], capture_output=True, text=True, timeout=timeout, env=_env(), **kwargs
    )


def whole(out: Path, others: frozenset[str] = frozenset()) -> dict:
    """Assert ``out`` holds one command's outputs whole: its manifest lists exactly the files
    there (besides ``others``), each with the size and SHA-256 it lists. Returns the
    manifest with the run's metrics under "metrics"."""
    manifest = json.loads((out / MANIFEST).read_text())
    names = {p.name for p in out.iterdir()}
    assert names == set(manifest["files"]) | {MANIFEST} | others, names
    for name, facts in manifest["files"].items():
        data = (out / name).read_bytes()
        assert len(data) == facts["bytes"], name
        assert hashlib.sha256(data).hexdigest() == facts["sha256"], name
    manifest["metrics"] = json.loads((out / "metrics.json").read_text())
    return manifest


def leftovers(out: Path) -> list[str]:
    return [p.name for p in out.parent.iterdir() if p.name.startswith(staging_prefix(out))]


def run_args(out: Path, duration: float, *extra: str) -> list[str]:
    return ["run", "report-sim1", "--out", str(out), "--set", f"duration_s={duration}", *extra]


@pytest.mark.slow
def test_sigkill_at_random_instants_never_leaves_a_mixed_folder(tmp_path):
    """20 runs killed at random instants over an older run's folder: each time the folder is
    the previous run whole or the new one whole; the next run removes the leftovers."""
    out = tmp_path / "out"
    began = time.monotonic()
    first = cli(*run_args(out, 100.0))  # a 2.5 MB trajectory and figures
    assert first.returncode == 0, first.stderr
    whole_run_s = time.monotonic() - began
    previous = whole(out)["metrics"]["end_time_s"]
    rng = random.Random(8)
    outcomes = {"previous": 0, "new": 0}
    for trial in range(20):
        duration = 101.0 + trial
        proc = start(*run_args(out, duration, "--force"))
        # instants spread over twice a whole run (the machine may be slower now), jittered
        time.sleep(whole_run_s * (0.05 + 1.95 * trial / 19) * rng.uniform(0.9, 1.1))
        proc.kill()
        proc.communicate()
        end = whole(out)["metrics"]["end_time_s"]
        assert end in (previous, duration)
        outcomes["new" if end == duration else "previous"] += 1
        previous = end
    assert outcomes["previous"] and outcomes["new"], outcomes  # the kills spanned both
    done = cli(*run_args(out, 3.0, "--force"))
    assert done.returncode == 0, done.stderr
    assert whole(out)["metrics"]["end_time_s"] == 3.0
    assert leftovers(out) == []


def test_a_file_size_limit_fails_in_one_line_and_keeps_the_previous_run(tmp_path):
    out = tmp_path / "out"
    assert cli(*run_args(out, 2.0, "--no-figures")).returncode == 0
    before = whole(out)

    def limit() -> None:  # the 60 s trajectory is about 1.5 MB
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

    proc = cli(*run_args(out, 60.0, "--no-figures", "--force"), preexec_fn=limit)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith(f"error: cannot write the outputs into '{out}': File too large")
    assert whole(out) == before
    assert leftovers(out) == []


def test_a_second_writer_is_refused_while_the_first_holds_the_folder(tmp_path):
    out = tmp_path / "out"
    with OutputFolder(out, force=False, writes="files", command="test") as unit:
        proc = cli(*run_args(out, 1.0, "--no-figures"))
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        assert proc.stderr == (
            f"error: --out: '{out}' is being written by another quadfield command: wait for "
            "it to finish or choose another folder\n"
        )
        (unit.path / "metrics.json").write_text("{}")
        unit.commit()
    assert whole(out)["files"].keys() == {"metrics.json"}
    # with the folder free again, a command replaces it
    assert cli(*run_args(out, 1.0, "--no-figures", "--force")).returncode == 0
    assert whole(out)["metrics"]["end_time_s"] == 1.0


@pytest.mark.slow
def test_two_writers_at_once_leave_one_run_whole(tmp_path):
    out = tmp_path / "out"
    procs = [start(*run_args(out, d, "--force")) for d in (20.0, 30.0)]
    results = [(p.wait(timeout=300), p.communicate()[1]) for p in procs]
    for code, err in results:
        assert code in (0, 2), err
        if code == 2:
            assert "is being written by another quadfield command" in err
    assert 0 in [code for code, _ in results]
    assert whole(out)["metrics"]["end_time_s"] in (20.0, 30.0)
    assert leftovers(out) == []


CTRL_C_SCRIPT = """
import os, signal, sys
# Ctrl-C as a shell gives it, whatever this test's runner left to its children (an ignored
# or blocked SIGINT is inherited across exec)
signal.signal(signal.SIGINT, signal.default_int_handler)
signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
import quadfield
from quadfield.cli import run_cli
sets = sys.argv[2:]
# compile the loop in this process first, so that the interrupt lands in flight
quadfield.simulate(quadfield.load_scenario("report-sim2", [*sets[1::2], "duration_s=1"]))
print("ready", flush=True)
code = run_cli(["run", "report-sim2", "--out", sys.argv[1], *sets, "--set", "duration_s=100000"])
sys.stdout.flush()
os._exit(code)
"""


@pytest.mark.slow
def test_ctrl_c_writes_what_was_computed_and_exits_130(tmp_path):
    """SIGINT during a long laser run: the run stops within a chunk, its outputs so far are
    written as one unit with status interrupted, one line, exit code 130."""
    sets = ["--set", 'sensing="laser"', "--set", "laser.horizontal_rays=3000"]
    sets += ["--set", "output_dt_s=1.0"]  # few rows: the time measured is the stop's
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-c", CTRL_C_SCRIPT, str(out), *sets],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(),
    )  # fmt: skip
    assert proc.stdout is not None and proc.stdout.readline() == "ready\n"
    time.sleep(3.0)  # in flight: a 10^5 s laser run lasts about a minute
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert time.monotonic() - sent < 2.0
    assert proc.returncode == 130, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("interrupted: at t = "), stderr
    assert stdout == ""
    metrics = whole(out)["metrics"]
    assert metrics["status"] == "interrupted"
    assert metrics["stopped_by"].startswith("interrupted at t = ")
    assert 0 < metrics["end_time_s"] < 100000
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    # the last state may be one an output step away from the last row: its step had not run
    assert rows[-1, 0] <= metrics["end_time_s"] <= rows[-1, 0] + 1.0 and rows.shape[0] > 10
    assert np.isfinite(np.delete(rows, [18, 24], axis=1)).all()
    assert leftovers(out) == []


def test_interrupt_before_anything_is_computed_writes_nothing(tmp_path):
    out = tmp_path / "out"
    assert cli(*run_args(out, 1.0, "--no-figures")).returncode == 0
    before = whole(out)
    proc = start(*run_args(out, 1.0, "--no-figures", "--force"))
    time.sleep(0.3)  # still importing
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    if proc.returncode == 0:  # this machine was fast enough to finish: nothing to check
        pytest.skip("the run finished before the interrupt")
    assert proc.returncode == 130 and len(stderr.strip().splitlines()) == 1, stderr
    assert "Traceback" not in stderr
    assert whole(out) == before


# --- write failures --------------------------------------------------------------------------


def test_standard_output_that_cannot_be_written_is_one_line_exit_1():
    with open("/dev/full", "w") as full:
        proc = subprocess.run(
            [*_command(), "show", "report-sim1"], stdout=full, stderr=subprocess.PIPE,
            text=True, env=_env(), timeout=60,
        )  # fmt: skip
    assert proc.returncode == 1
    assert proc.stderr == "error: cannot write standard output: No space left on device\n"
    closed = subprocess.run(
        [*_command(), "show", "report-sim1"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        text=True, env=_env(), timeout=60, preexec_fn=lambda: os.close(1),
    )  # fmt: skip
    assert closed.returncode == 1
    assert closed.stderr == "error: cannot write standard output: standard output is closed\n"


def test_a_file_writer_never_replaces_a_device_a_fifo_or_a_folder(tmp_path):
    result = quadfield.simulate(quadfield.load_scenario("report-sim1", ["duration_s=0.1"]))
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    (tmp_path / "folder").mkdir()
    for target in (Path("/dev/full"), Path("/dev/null"), fifo, tmp_path / "folder"):
        kind = os.stat(target).st_mode
        for write in (result.to_csv, result.write_metrics):
            with pytest.raises(InputError, match="is not a regular file"):
                write(target)
        assert os.stat(target).st_mode == kind  # still what it was
    link = tmp_path / "link.csv"
    link.symlink_to(tmp_path / "real.csv")
    result.to_csv(link)  # a link is followed: its target is written
    assert link.is_symlink() and (tmp_path / "real.csv").is_file()


def test_an_out_that_is_the_current_folder_is_refused(tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    proc = cli("run", "report-sim1", "--out", ".", "--force", cwd=tmp_path)
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1, proc.stderr
    assert "is the current folder or holds it" in proc.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]


def test_force_keeps_a_users_files_and_drops_the_previous_runs(tmp_path):
    """The previous run's figures are not left beside a run without figures (the manifest
    says they were that run's); the user's own file is carried over."""
    out = tmp_path / "out"
    assert cli(*run_args(out, 1.0)).returncode == 0
    (out / "notes.txt").write_text("mine")
    proc = cli(*run_args(out, 2.0, "--no-figures", "--force"))
    assert proc.returncode == 0, proc.stderr
    manifest = whole(out, others=frozenset({"notes.txt"}))
    assert set(manifest["files"]) == {"metrics.json", "trajectory.csv", "scenario.toml"}
    assert (out / "notes.txt").read_text() == "mine"
    (out / "sub").mkdir()
    refused = cli(*run_args(out, 1.0, "--no-figures", "--force"))
    assert refused.returncode == 2 and "holds folders or special files (sub)" in refused.stderr


# --- the API's file functions refuse bad input with InputError ---------------------------------


def test_result_files_refuse_bad_arguments_and_read_back(tmp_path):
    result = quadfield.simulate(quadfield.load_scenario("report-sim1", ["duration_s=0.1"]))
    for bad in (5, None, 2.5, ["a.csv"]):
        for call in (result.to_csv, result.write_metrics, quadfield.read_csv):
            with pytest.raises(InputError, match="expected a file path"):
                call(bad)
    with pytest.raises(InputError, match="no signal 'nope'"):
        result.signal("nope")
    path = result.to_csv(tmp_path / "t.csv")
    back = quadfield.read_csv(path)
    np.testing.assert_allclose(np.column_stack(list(back.values())), result.rows, rtol=1e-9)
    (tmp_path / "bad.csv").write_text("a,b\n1,2,3\n")
    (tmp_path / "latin.csv").write_bytes(b"t,x\n1,\xe9\n")
    for name, problem in (("bad.csv", "2 names in the header but 3 columns"),
                          ("latin.csv", "UTF-8"), ("missing.csv", "no such file")):  # fmt: skip
        with pytest.raises(InputError, match=problem):
            quadfield.read_csv(tmp_path / name)
    for special in ("/dev/zero", str(tmp_path)):
        with pytest.raises(InputError):
            quadfield.read_csv(special)


def test_a_failed_swap_is_one_line_and_keeps_the_previous_run(tmp_path, monkeypatch, capsys):
    """The last step (the exchange) fails: one line naming the folder once, exit 1, the
    previous outputs as they were and no staging folder left."""
    import errno

    from quadfield.cli import run_cli
    from quadfield.io import outputs

    out = tmp_path / "out"
    assert cli(*run_args(out, 1.0, "--no-figures")).returncode == 0
    before = whole(out)

    def full(staging: Path, target: Path) -> None:
        raise OSError(errno.ENOSPC, "No space left on device", str(target))

    monkeypatch.setattr(outputs, "_exchange", full)
    capsys.readouterr()
    assert run_cli(run_args(out, 2.0, "--no-figures", "--force")) == 1
    err = capsys.readouterr().err
    assert err == (
        f"error: cannot write the outputs into '{out}': No space left on device ({out}); "
        "it holds its previous outputs\n"
    )
    assert whole(out) == before
    assert leftovers(out) == []
