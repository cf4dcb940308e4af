"""Live flight (design §16): a run changed in flight, paced to the wall clock, steered from the
shell."""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import quadfield
from quadfield.errors import InputError
from quadfield.live.runner import LiveRun, Pacer, obstacle_from_words, parse_speed
from quadfield.world.shapes import cast_ray, nearest

QUADFIELD = Path(sys.executable).with_name("quadfield")


@pytest.mark.parametrize("plant", ["model", "chain", "mujoco"])
def test_a_goal_changed_mid_flight_is_reached(plant):
    live = LiveRun(quadfield.load_scenario("report-sim1"), plant, duration_s=90)
    live.advance_to(10.0)
    assert live.goals[0].reached_at_s is None
    live.set_goal(1.0, 8.0, 6.0, math.radians(45))
    live.advance_to(90.0)
    visit = live.goals[-1]
    assert visit.set_at_s == pytest.approx(10.0) and visit.reached_at_s is not None
    assert np.linalg.norm(live.position() - [1.0, 8.0, 6.0]) < 0.1
    snaps = live.snapshots()
    assert len(snaps) == live.n_rows and snaps[-1].goal[:3] == (1.0, 8.0, 6.0)
    rows = live.result().rows
    assert np.array_equal(np.array([s.state for s in snaps]), rows[:, 1:15])
    assert live.status == "completed"


def test_until_it_changes_a_live_run_is_the_offline_run():
    sc = quadfield.load_scenario("report-sim2")
    live = LiveRun(sc, "model")
    while live.step(1237):
        pass
    assert np.array_equal(live.result().rows, quadfield.simulate(sc, "model").rows)


@pytest.mark.parametrize(
    "goal, words",
    [
        ((3.0, 5.0, 7.0), "inside obstacle 0"),
        ((2e6, 0.0, 7.0), "outside the world's bounds"),
        ((2e4, 0.0, 7.0), "not within limits.divergence_m"),
        ((math.nan, 0.0, 7.0), "finite"),
        ((0.0, math.inf, 7.0), "finite"),
    ],
)
def test_a_bad_goal_is_refused_with_its_reason_and_changes_nothing(goal, words):
    live = LiveRun(quadfield.load_scenario("report-sim1"), "model", duration_s=2)
    live.step(100)
    before = live.spec
    with pytest.raises(InputError) as caught:
        live.set_goal(*goal)
    assert words in caught.value.problem and "\n" not in caught.value.message
    assert live.spec is before and len(live.goals) == 1
    assert live.step(100)


def test_obstacles_change_the_world_the_loop_senses():
    live = LiveRun(quadfield.load_scenario("report-sim1"), "model", duration_s=20)
    live.step(2000)
    index = live.add_obstacle(obstacle_from_words(["sphere", "4", "4", "7", "0.8"]))
    assert index == 1 and len(live.describe_obstacles()) == 2
    live.step(10)
    snap = live.snapshots()[-1]
    x, y, z = snap.state[:3]
    expected = nearest(snap.kinds, snap.data, x, y, z)[1] - snap.radius_m
    assert snap.rho_m == pytest.approx(expected, abs=1e-12) and snap.kinds.shape == (2,)
    with pytest.raises(InputError, match="the vehicle would lie inside it"):
        live.add_obstacle({"type": "sphere", "center_m": list(live.position()), "radius_m": 1.0})
    with pytest.raises(InputError, match="the goal would lie inside it"):
        live.add_obstacle({"type": "sphere", "center_m": [7.0, 7.0, 7.0], "radius_m": 0.5})
    with pytest.raises(InputError, match="radius_m"):
        live.add_obstacle({"type": "sphere", "center_m": [1.0, 1.0, 1.0], "radius_m": -1.0})
    with pytest.raises(InputError, match="no obstacle 5"):
        live.remove_obstacle(5)
    live.remove_obstacle(0)
    assert live.describe_obstacles() == ["0: sphere center_m [4.0, 4.0, 7.0], radius_m 0.8"]
    assert live.step(10)


def test_mujoco_sees_an_obstacle_added_in_flight():
    """The scene is rebuilt around the vehicle: its laser's rays meet the new sphere where
    ``world.shapes`` says they do."""
    sc = quadfield.load_scenario("report-sim1", ['sensing="laser"'])
    live = LiveRun(sc, "mujoco", duration_s=5)
    live.step(200)
    p = live.position()
    live.add_obstacle({"type": "sphere", "center_m": [p[0] + 2.0, p[1], p[2]], "radius_m": 0.5})
    live.step(300)  # past the next scan
    scan = live.snapshot().scan
    R = np.asarray(quadfield.model.frames.rotation_WB(*scan.rpy_rad))
    kinds, data = live.spec.world.kinds, live.spec.world.data
    seen = 0
    for r, d in zip(scan.ranges_m, scan.dirs_B @ R.T, strict=True):
        t, index = cast_ray(kinds, data, *scan.position_m, *d, scan.max_range_m)
        if index == 1:
            seen += 1
            assert r == pytest.approx(t, abs=1e-9)
    assert seen > 5


def test_speed_words_and_obstacle_words_are_checked():
    assert parse_speed("max") == math.inf and parse_speed(" 2.5 ") == 2.5
    for bad in ("fast", "1e999", "-inf", "x" * 10_000):
        with pytest.raises(InputError) as caught:
            parse_speed(bad)
        assert len(caught.value.message) < 300
    for words in (["cube", "1"], ["sphere", "1", "2"], ["sphere", "a", "b", "c", "d"], []):
        with pytest.raises(InputError):
            obstacle_from_words(words)
    pacer = Pacer(LiveRun(quadfield.load_scenario("report-sim1"), "model", duration_s=1))
    for bad in (0.0, 0.05, 5000.0, math.nan, "1"):
        with pytest.raises(InputError):
            pacer.set_speed(bad)


@pytest.mark.slow
@pytest.mark.parametrize("speed", [1.0, 10.0])
def test_the_pacer_tracks_the_wall_clock(speed):
    """Over 30 s of wall time the simulated time stays within 2 slices (40 ms) times the
    speed of speed x wall time, sampled every 0.5 s; nothing overruns on Sim 1."""
    live = LiveRun(quadfield.load_scenario("report-sim1"), "model", duration_s=400)
    live.step(1)  # the loop compiled (or loaded) before the clock starts
    pacer = Pacer(live)
    pacer.set_speed(speed)
    t0_sim = live.t_s
    pacer.start()
    t0 = time.monotonic()
    worst = 0.0
    try:
        while (elapsed := time.monotonic() - t0) < 30.0:
            time.sleep(0.5)
            elapsed = time.monotonic() - t0
            with live.lock:
                worst = max(worst, abs(live.t_s - t0_sim - speed * elapsed))
    finally:
        pacer.stop()
    assert worst <= 2 * pacer.slice_s * speed + 0.01, worst
    assert pacer.stats.overruns == 0 and not pacer.errors


def test_pause_step_and_resume():
    live = LiveRun(quadfield.load_scenario("report-sim1"), "model", duration_s=60)
    pacer = Pacer(live)
    pacer.set_speed(10.0)
    pacer.start()
    try:
        time.sleep(0.3)
        pacer.pause()
        time.sleep(0.1)
        held = live.t_s
        time.sleep(0.3)
        assert live.t_s == held
        pacer.step(7)
        assert live.t_s == pytest.approx(held + 0.007)
        pacer.resume()
        time.sleep(0.3)
        assert live.t_s > held + 1.0
    finally:
        pacer.stop()


def test_a_listener_that_fails_is_dropped_and_the_run_goes_on():
    live = LiveRun(quadfield.load_scenario("report-sim1"), "model", duration_s=30)
    got = []

    def broken(snap):
        raise RuntimeError("viewer gone")

    pacer = Pacer(live, viewers=[broken], recorders=[got.append])
    pacer.set_speed(math.inf)
    pacer.start()
    time.sleep(0.5)
    pacer.stop()
    assert pacer.errors == ["broken: viewer gone"] and not pacer.viewers
    assert len(got) == live.n_rows > 100


# --- the shell ---------------------------------------------------------------------------------


def test_the_shell_from_a_pipe(tmp_path):
    import subprocess

    out = tmp_path / "saved"
    script = "\n".join(
        [
            "help",
            "goal 0 7 7",
            "goal 3 5 7",
            "bogus",
            "obstacle add sphere 2 9 7 0.4",
            "obstacle add sphere 1",
            "obstacle list",
            "step x",
            "x" * 50_000,
            "speed 0.01",
            "status",
            f"save {out}",
            "quit",
        ]
    )
    proc = subprocess.run(
        [str(QUADFIELD), "shell", "report-sim1", "--speed", "max", "--duration", "30"],
        input=script, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert "goal (0, 7, 7) m" in text
    assert "error: live run of 'report-sim1': key 'goal': lies inside obstacle 0" in text
    assert "error: unknown command 'bogus'; type help" in text
    assert "error: obstacle add: sphere takes 4 numbers, got 1" in text
    assert "1: sphere center_m [2.0, 9.0, 7.0], radius_m 0.4" in text
    assert "error: step: give a whole number of ticks" in text
    assert "outside [0.1, 1000]" in text
    assert "Traceback" not in proc.stderr + text
    assert max(len(line) for line in text.splitlines()) < 400  # a huge command is not echoed
    saved = quadfield.read_csv(out / "trajectory.csv")
    assert len(saved["t"]) > 10 and (out / "goals.json").is_file() and (out / "xy.png").is_file()
    again = quadfield.load_scenario(str(out / "scenario.toml"))
    assert again.name == "report-sim1"
    import json

    log = json.loads((out / "goals.json").read_text())
    assert [g["goal"][:3] for g in log["goals"]] == [[7.0, 7.0, 7.0], [0.0, 7.0, 7.0]]
    change = log["world_changes"][0]
    assert change["added"] == 1 and change["obstacle"]["radius_m"] == 0.4


@pytest.mark.slow
def test_the_shell_on_a_terminal(tmp_path):
    """Driven through a pseudo-terminal: the prompt, a goal changed mid-flight and reached,
    a bad command that leaves the run going, save, quit."""
    pexpect = pytest.importorskip("pexpect")
    env = {**os.environ, "PROMPT_TOOLKIT_NO_CPR": "1", "TERM": "dumb", "COLUMNS": "200"}
    child = pexpect.spawn(
        str(QUADFIELD),
        ["shell", "report-sim1", "--speed", "20", "--duration", "200"],
        env=env, encoding="utf-8", timeout=60, dimensions=(40, 200),
    )  # fmt: skip
    try:
        child.expect("type help")
        child.expect("quadfield> ")
        child.sendline("goal 1 8 6 45")
        child.expect(r"goal \(1, 8, 6\) m, yaw 45 deg")
        child.sendline("nonsense 3")
        child.expect("unknown command 'nonsense'")
        deadline = time.monotonic() + 40
        reached = False
        while time.monotonic() < deadline and not reached:
            child.sendline("status")
            child.expect(r"\| (completed|collided|implausible|trapped|diverged)")
            reached = "reached at" in child.before and "goal (1, 8, 6)" in child.before
            time.sleep(0.5)
        assert reached
        out = tmp_path / "saved"
        child.sendline(f"save {out}")
        child.expect("wrote ")
        child.sendline("quit")
        child.expect(pexpect.EOF)
    finally:
        child.close()
    assert child.exitstatus == 0
    saved = quadfield.read_csv(out / "trajectory.csv")
    assert np.linalg.norm([saved["x"][-1] - 1.0, saved["y"][-1] - 8.0, saved["z"][-1] - 6.0]) < 0.2


def test_the_example_session_runs_clean(tmp_path):
    """examples/live_session.txt, piped into the shell: every command succeeds, the goal is
    reached, the run is saved."""
    import subprocess

    example = Path(__file__).resolve().parents[2] / "examples" / "live_session.txt"
    proc = subprocess.run(
        [str(QUADFIELD), "shell", "report-sim1", "--paused"],
        stdin=example.open(), capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "error:" not in proc.stdout + proc.stderr
    assert "reached at" in proc.stdout
    assert (tmp_path / "out" / "live-example" / "goals.json").is_file()
