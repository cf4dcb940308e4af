"""The kernel cache warm-up (``python -m quadfield.sim.warmup``, run by ``make setup``).

It compiles every loop the shipped commands fly (the same numba types as the runs of
``quadfield paper``, the built-in scenarios and the examples on either plant), leaves a stamp
so that a second call does nothing, and afterwards those commands compile nothing.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import quadfield
from quadfield import paper, paper_gazebo
from quadfield.sim import warmup

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))


def loop_signature(scenario, plant: str) -> tuple | None:
    """The numba types the loop of this run is compiled for, one compilation each: the
    compiled loop's ``run_loop``, or the sampled loop's ``control_tick`` (MuJoCo, or a sampled
    controller); None for a run that cannot fly (the chain with limits)."""
    from numba import typeof

    from quadfield.scenario.checks import control_period
    from quadfield.sim.compile import compile_run
    from quadfield.sim.sampled import controller_spec

    try:
        run = compile_run(scenario, plant)
    except quadfield.InputError:
        return None
    period = control_period(run.scenario)
    if plant == "mujoco" or period is not None:
        spec = controller_spec(run.spec, run.scenario, period or run.scenario.dt_s)
        return ("sampled", typeof(spec), typeof(run.scratch), typeof(run.outputs))
    return tuple(typeof(arg) for arg in (run.spec, run.x0, run.scratch, run.outputs))


def test_the_warm_up_flies_every_loop_the_commands_fly():
    warm = [
        (
            c.batch,
            loop_signature(quadfield.load_scenario(warmup.SCENARIO, list(c.overrides)), c.plant),
        )
        for c in warmup.combinations()
    ]
    assert len(set(warm)) == len(warm) == 18  # no combination twice
    # the batch kernel of every shipped sweep (its runs' records are one numba type)
    from quadfield.sweep.spec import load_sweep

    sweeps = sorted((ROOT / "sweeps").glob("*.toml"))
    assert sweeps
    for path in sweeps:
        plan = load_sweep(path)
        for run in (0, plan.n_runs - 1):
            sig = loop_signature(plan.scenario(run), plan.plant or "model")
            assert (True, sig) in warm, (path.name, run)
    warm = [sig for batch, sig in warm if not batch]
    flown = {}
    gazebo = {label for label, _, _ in paper_gazebo.planned_runs()}
    for label, name, overrides in paper.planned_runs():
        sc = quadfield.load_scenario(name, overrides)
        for plant in [sc.plant] if label in gazebo else ["model", "chain"]:
            flown[f"paper {label} {plant}"] = (sc, plant)
    for name in quadfield.builtin_names():
        for plant in warmup.PLANTS:
            flown[f"run {name} {plant}"] = (quadfield.load_scenario(name), plant)
            laser = quadfield.load_scenario(name, ['sensing="laser"'])
            flown[f"run {name} laser {plant}"] = (laser, plant)
    assert EXAMPLES
    for path in EXAMPLES:
        for plant in warmup.PLANTS:
            flown[f"run {path.name} {plant}"] = (quadfield.load_scenario(str(path)), plant)
    signatures = {key: loop_signature(*run) for key, run in flown.items()}
    missing = [key for key, sig in signatures.items() if sig is not None and sig not in warm]
    assert not missing
    assert all(sig is not None for key, sig in signatures.items() if "chain" not in key)


def warmup_command(folder: Path, *args: str, **env: str) -> subprocess.CompletedProcess:
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(folder), **env}
    return subprocess.run(
        [sys.executable, "-m", "quadfield.sim.warmup", *args],
        env=environment,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_a_finished_warm_up_is_not_repeated(tmp_path, monkeypatch):
    """The stamp names the source digest, numba and Python; it is stale once a source file
    is newer (numba's entries are keyed by the source files' times)."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert warmup._cache_folder() == tmp_path
    assert not warmup.is_warm(tmp_path)
    (tmp_path / "warm-0000000000000000-numba0.1-py30.stamp").touch()  # another source's
    warmup._mark_warm(tmp_path)
    (stamp,) = tmp_path.glob("warm-*.stamp")
    assert quadfield._jit_cache.source_digest() in stamp.name
    assert warmup.is_warm(tmp_path)
    proc = warmup_command(tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == f"kernel cache: warm already ({tmp_path})\n"
    assert [p.name for p in tmp_path.iterdir()] == [stamp.name]  # nothing compiled or saved
    os.utime(stamp, (0, 0))
    assert not warmup.is_warm(tmp_path)


def test_nothing_to_warm_without_the_compiler(tmp_path):
    proc = warmup_command(tmp_path, NUMBA_DISABLE_JIT="1")
    assert proc.returncode == 0, proc.stderr
    assert "NUMBA_DISABLE_JIT" in proc.stdout
    assert not list(tmp_path.iterdir())


def test_a_bad_argument_is_one_line(tmp_path):
    proc = warmup_command(tmp_path, "--plants")
    assert proc.returncode == 2
    assert proc.stderr == "usage: python -m quadfield.sim.warmup [--force]\n"


def test_an_error_in_a_worker_reaches_the_caller_naming_the_combination():
    """Whatever the error (an InputError cannot be sent back between processes as it is)."""
    with pytest.raises(warmup.WarmUpError) as info:
        warmup.warm_up(plants=("rocket",))
    message = str(info.value)
    assert message.startswith("rocket plant, ") and "InputError" in message
    assert "unknown plant 'rocket'" in message


@pytest.mark.slow
def test_after_the_warm_up_the_commands_compile_nothing(tmp_path):
    """Into an empty cache, three loops in two processes at once (so both write the same
    index files); then runs of those loops from the command line load everything."""
    cache = tmp_path / "cache"
    code = (
        "from quadfield.sim.warmup import warm_up\n"
        "for label, seconds in warm_up(plants=('chain',)):\n"
        "    print(label)\n"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=900
    )
    assert proc.returncode == 0, proc.stderr
    assert sorted(proc.stdout.splitlines()) == sorted(
        c.label for c in warmup.combinations(("chain",))
    )
    exe = Path(sys.executable).with_name("quadfield")
    runs = {
        "exact": ["run", "report-sim1", "--no-figures"],
        "laser (with its scan figures)": ["run", "report-sim3", "--set", 'sensing="laser"'],
        "tracking": ["run", str(ROOT / "examples" / "circle_tracking.toml"), "--no-figures"],
    }
    for what, args in runs.items():
        out = tmp_path / what.split()[0]
        proc = subprocess.run(
            [str(exe), *args, "--plant", "chain", "--out", str(out)],
            env={**env, "NUMBA_DEBUG_CACHE": "1"},
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
        log = proc.stdout + proc.stderr
        assert "data loaded" in log, what
        saved = [line for line in log.splitlines() if "data saved" in line]
        assert not saved, (what, saved)
