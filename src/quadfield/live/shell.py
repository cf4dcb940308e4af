"""The control shell: a live run and a prompt to steer it (design §16).

The report's control shell published new goals to the flying vehicle; this one also changes the
world, the pace, records and saves. Every command is one line; a bad one gets a one-line
explanation and the run flies on. On a terminal the prompt has history and completion
(prompt_toolkit); from a pipe or a file it reads one command per line, so a session can be
scripted.
"""

from __future__ import annotations

import math
import shlex
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from quadfield.errors import InputError, brief
from quadfield.live.runner import LiveRun, Pacer, obstacle_from_words, parse_speed

COMMANDS = {
    "goal": "goal X Y Z [YAW_DEG]       fly to a new goal (m; yaw in degrees, default kept)",
    "obstacle": "obstacle add KIND ARGS... | remove N | list   change the world "
    "(sphere X Y Z R; cylinder X Y R; box X Y Z SX SY SZ; capsule AX AY AZ BX BY BZ R)",
    "pause": "pause                      hold the run",
    "resume": "resume                     fly on",
    "step": "step [N]                   fly N control ticks (default 1), meant while paused",
    "speed": "speed F | max              simulated seconds per wall second (0.1-1000) or max",
    "status": "status                     time, position, goal, distance, clearance, status",
    "record": "record FILE.mcap | stop    record a ROS 2 bag from now on / finish it",
    "save": "save DIR                   write the run so far as `quadfield run` does",
    "help": "help                       this list",
    "quit": "quit                       end the run and leave (also: exit, Ctrl-D)",
}
"""The shell's commands and their one-line help."""


class Shell:
    """A live run, its pacer and the commands that steer them. ``say`` prints one line."""

    def __init__(self, live: LiveRun, pacer: Pacer, say: Callable[[str], None]):
        self.live, self.pacer, self.say = live, pacer, say
        self.recorder: Any = None
        self.view: Any = None

    # --- the commands -------------------------------------------------------------------

    def run_line(self, line: str) -> bool:
        """Carry out one command line; returns False when the shell should end. A bad
        command is one line of explanation (the run goes on)."""
        try:
            words = shlex.split(line)
        except ValueError as exc:
            self.say(f"error: {exc}")
            return True
        if not words or words[0].startswith("#"):  # nothing, or a comment
            return True
        name, args = words[0].lower(), words[1:]
        if name in ("quit", "exit"):
            return False
        handler = getattr(self, f"_do_{name}", None)
        if handler is None:
            self.say(f"error: unknown command {brief(name)}; type help")
            return True
        try:
            handler(args)
        except InputError as exc:
            self.say(f"error: {exc.message}")
        except OSError as exc:
            self.say(f"error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "))
        return True

    def _numbers(self, args: list[str], what: str) -> list[float]:
        try:
            values = [float(a) for a in args]
        except ValueError:
            raise InputError(what, None, f"numbers expected, got {' '.join(args)!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise InputError(what, None, "every number must be finite")
        return values

    def _do_goal(self, args: list[str]) -> None:
        if len(args) not in (3, 4):
            raise InputError("goal", None, "give X Y Z [YAW_DEG]")
        v = self._numbers(args, "goal")
        yaw = math.radians(v[3]) if len(v) == 4 else None
        with self.live.lock:
            goal = self.live.set_goal(v[0], v[1], v[2], yaw)
        self.pacer.refresh()
        self.say(
            f"goal ({goal[0]:g}, {goal[1]:g}, {goal[2]:g}) m, yaw {math.degrees(goal[3]):.4g} deg"
        )

    def _do_obstacle(self, args: list[str]) -> None:
        sub = args[0].lower() if args else ""
        with self.live.lock:
            if sub == "list":
                for line in self.live.describe_obstacles() or ["no obstacles"]:
                    self.say(line)
            elif sub == "add":
                index = self.live.add_obstacle(obstacle_from_words(args[1:]))
                self.say(self.live.describe_obstacles()[index])
            elif sub == "remove":
                if len(args) != 2 or not args[1].isdigit():
                    raise InputError("obstacle remove", None, "give the obstacle's index N")
                gone = self.live.remove_obstacle(int(args[1]))
                self.say(f"removed obstacle {args[1]}: {type(gone).__name__.lower()}")
            else:
                raise InputError("obstacle", None, "use: obstacle add|remove|list")

    def _do_pause(self, args: list[str]) -> None:
        self.pacer.pause()
        self.say(f"paused at t = {self.live.t_s:.3f} s")

    def _do_resume(self, args: list[str]) -> None:
        self.pacer.resume()
        self.say("resumed")

    def _do_step(self, args: list[str]) -> None:
        if len(args) > 1 or (args and not args[0].isdigit()):
            raise InputError("step", None, "give a whole number of ticks")
        n = int(args[0]) if args else 1
        if n > 10_000_000:
            raise InputError("step", None, "at most 10 000 000 ticks at once")
        self.pacer.step(n)
        self.say(f"t = {self.live.t_s:.3f} s")

    def _do_speed(self, args: list[str]) -> None:
        if len(args) != 1:
            raise InputError("speed", None, "give a factor (0.1-1000) or max")
        self.pacer.set_speed(parse_speed(args[0]))
        self.say(f"speed {'max' if self.pacer.speed == math.inf else f'{self.pacer.speed:g}x'}")

    def _do_status(self, args: list[str]) -> None:
        self.say(self.status_line())

    def status_line(self) -> str:
        """One line: time, position, goal, distance, clearance, status, pace."""
        live, pacer = self.live, self.pacer
        with live.lock:
            snap = live.snapshot()
            t, done = live.t_s, live.done
            goal, reached = live.goals[-1].goal, live.goals[-1].reached_at_s
            p = live.position()
            status = live.status
        rho = snap.rho_m if snap is not None else math.inf
        distance = float(np.linalg.norm(p - np.array(goal[:3])))
        pace = "paused" if pacer.paused else (
            "max" if pacer.speed == math.inf else f"{pacer.speed:g}x"
        )  # fmt: skip
        state = "ended" if done else pace
        got = f", reached at {reached:.2f} s" if reached is not None else ""
        view = ""
        if self.view is not None:
            view = (
                f" | foxglove {self.view.clients} client(s), {self.view.accepted} goal(s) "
                f"taken, {self.view.rejected} message(s) refused"
            )
        return (
            f"t {t:.2f} s ({state}, lag {pacer.stats.lag_s:.3f} s, overruns "
            f"{pacer.stats.overruns}) | position ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m | goal "
            f"({goal[0]:g}, {goal[1]:g}, {goal[2]:g}) m, {distance:.3f} m away{got} | "
            f"clearance {rho:.3f} m | {status}{view}"
        )

    def _do_help(self, args: list[str]) -> None:
        for line in COMMANDS.values():
            self.say(line)

    def _do_record(self, args: list[str]) -> None:
        if len(args) != 1:
            raise InputError("record", None, "give FILE.mcap, or stop")
        if args[0].lower() == "stop":
            if self.recorder is None:
                raise InputError("record", None, "nothing is being recorded")
            self._stop_recording()
            return
        if self.recorder is not None:
            raise InputError("record", None, "a recording runs already: record stop first")
        from quadfield.io.bag import BagWriter

        sc = self.live.scenario
        rate = sc.laser.rate_hz if sc.sensing == "laser" else None
        writer = BagWriter(Path(args[0]), where="record", scan_rate_hz=rate)
        writer.__enter__()
        with self.live.lock:
            self.recorder = writer
            self.pacer.recorders.append(writer.write)
        self.say(f"recording into {args[0]}")

    def _stop_recording(self) -> None:
        writer = self.recorder
        with self.live.lock:
            if writer.write in self.pacer.recorders:
                self.pacer.recorders.remove(writer.write)
            self.recorder = None
        writer.__exit__(None, None, None)
        self.say(f"recorded {getattr(writer, 'path', '')}")

    def _do_save(self, args: list[str]) -> None:
        if len(args) != 1:
            raise InputError("save", None, "give an output folder")
        with self.live.lock:
            result = self.live.result()
            goals = list(self.live.goals)
            changes = list(self.live.world_changes)
        names = save_run(result, goals, Path(args[0]), changes)
        self.say(f"wrote {', '.join(names)} into {args[0]}")

    def close(self) -> None:
        """End the session: the pacer stopped, a recording finished, the view closed."""
        self.pacer.stop()
        if self.recorder is not None:
            self._stop_recording()
        if self.view is not None:
            self.view.close()


def save_run(result: Any, goals: list, out: Path, world_changes: list | None = None) -> list[str]:
    """Write a live run so far into ``out`` as ``quadfield run`` does (metrics.json,
    trajectory.csv, scenario.toml as started, the figures, manifest.json, as one unit) plus
    goals.json (every goal, when set and when reached, and every obstacle added or removed in
    flight); returns the names written. Refuses a folder holding files (``--force`` is not
    offered: pick a new one)."""
    import json

    from quadfield.io.outputs import MANIFEST, OutputFolder
    from quadfield.scenario.loader import scenario_to_toml
    from quadfield.sim.result import atomic_write
    from quadfield.viz.figures import plot_outputs, plot_xy, plot_xz_yz, save

    with OutputFolder(out, force=False, writes="a saved live run", command="save") as unit:
        folder = unit.path
        written = [
            result.write_metrics(folder / "metrics.json"),
            result.to_csv(folder / "trajectory.csv"),
        ]
        text = scenario_to_toml(result.scenario)
        written.append(atomic_write(folder / "scenario.toml", lambda f: f.write(text)))
        log = [{"goal": list(g.goal), "set_at_s": g.set_at_s, "reached_at_s": g.reached_at_s}
               for g in goals]  # fmt: skip
        body = json.dumps({"goals": log, "world_changes": world_changes or []}, indent=2) + "\n"
        written.append(atomic_write(folder / "goals.json", lambda f: f.write(body)))
        if len(result.t):
            for name, plot in (("xy.png", plot_xy), ("xz_yz.png", plot_xz_yz),
                               ("outputs.png", plot_outputs)):  # fmt: skip
                written.append(save(plot(result), folder / name))
        unit.commit({"scenario": result.scenario.name, "plant": result.plant, "live": True})
    return [p.name for p in written] + [MANIFEST]


def _lines(stream: TextIO) -> Iterator[str]:
    for line in stream:
        yield line.rstrip("\n")


def interact(shell: Shell, stdin: TextIO = sys.stdin) -> None:
    """Read commands until quit or end of input: prompt_toolkit on a terminal (history,
    completion, the run's messages above the prompt), plain lines otherwise."""
    if stdin.isatty():
        from prompt_toolkit import PromptSession
        from prompt_toolkit.completion import NestedCompleter
        from prompt_toolkit.history import InMemoryHistory
        from prompt_toolkit.patch_stdout import patch_stdout

        completer = NestedCompleter.from_nested_dict(
            {
                **{name: None for name in COMMANDS},
                "obstacle": {
                    "add": {"sphere": None, "cylinder": None, "box": None, "capsule": None},
                    "remove": None,
                    "list": None,
                },
                "record": {"stop": None},
                "speed": {"max": None, "1": None, "10": None},
            }
        )
        session: Any = PromptSession(history=InMemoryHistory(), completer=completer)
        with patch_stdout():
            while True:
                try:
                    line = session.prompt("quadfield> ")
                except (EOFError, KeyboardInterrupt):
                    break
                if not shell.run_line(line):
                    break
        return
    for line in _lines(stdin):
        if not shell.run_line(line):
            break
