"""Sweep files: a base scenario, fixed settings, a grid and seeded random draws (design §18).

A sweep file is TOML::

    name = "ka-kr"
    base = "report-sim1"          # a built-in scenario, or a path relative to this file
    seed = 1                      # the random draws' seed

    [set]                         # every run: dotted scenario keys
    duration_s = 40.0

    [grid]                        # every combination, in file order (the last key fastest)
    "gains.k_a" = [0.5, 1.0, 2.0]
    "gains.k_r" = [0.5, 1.0]

    [random]                      # per grid point, ``runs`` runs with seeded draws
    runs = 20
    "start.position_m.1" = { uniform = [-1.0, 1.0] }
    "laser.seed" = { integers = [0, 4294967296] }

    [world]                       # a world generator: its obstacles, start and goal
    generator = "poisson_forest"  # its parameters are keys "world.<name>", its seed "world.seed"
    density_per_m2 = 0.1

    [output]
    trajectories = false          # keep each run's path every trajectory_dt_s (s)

Run ``i`` is grid point ``i // runs`` and draw ``i % runs``; its draws come from
``numpy.random.default_rng((seed, i))``, so a run's values depend on nothing but the file and
``i`` (not on chunks, workers or machines). Every grid value, and the ends of every draw's
range (every choice; a normal draw's mean), is checked against the base scenario at load time,
so an impossible value is refused before any run flies; a combination refused only together
(or a normal draw's tail outside a key's range) is a row with the status ``refused``.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadfield.errors import InputError, brief, check_nesting, read_text
from quadfield.scenario.loader import _parse_toml, read_raw, scenario_from_dict, set_key
from quadfield.scenario.schema import Scenario

MAX_RUNS = 10_000_000
"""The most runs one sweep file may ask for."""
MAX_GRID_VALUES = 100_000
"""The most values one grid key may list."""
MAX_CHUNK_RUNS = 65_536
"""The most runs of one chunk (``output.chunk_runs``)."""
DEFAULT_CHUNK_RUNS = 128
"""Runs per chunk when ``output.chunk_runs`` is not given: what a chunk file holds."""
DISTRIBUTIONS = {
    "uniform": "[low, high]: uniform in [low, high)",
    "loguniform": "[low, high] with 0 < low: log-uniform in [low, high)",
    "normal": "[mean, std] with std > 0",
    "integers": "[low, high]: an integer in [low, high) (high excluded)",
    "choice": "[a, b, ...]: one of the values, each equally likely",
}
"""The random draws a ``[random]`` key may ask for, with the arguments each takes."""
TOP_KEYS = (
    "name",
    "description",
    "base",
    "plant",
    "seed",
    "set",
    "grid",
    "random",
    "world",
    "output",
)
OUTPUT_KEYS = ("trajectories", "trajectory_dt_s", "chunk_runs")
WORLD_PREFIX = "world."


@dataclass(frozen=True)
class Draw:
    """One ``[random]`` key: its distribution and arguments."""

    key: str
    kind: str
    args: tuple[Any, ...]

    def sample(self, rng: np.random.Generator) -> Any:
        """One value drawn from ``rng`` (a Python float, int or the chosen value)."""
        a = self.args
        if self.kind == "uniform":
            return float(rng.uniform(a[0], a[1]))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))
        if self.kind == "normal":
            return float(rng.normal(a[0], a[1]))
        if self.kind == "integers":
            return int(rng.integers(a[0], a[1]))
        return copy.deepcopy(a[int(rng.integers(0, len(a)))])

    def extremes(self) -> list[Any]:
        """The values whose validity stands for every draw's (the ends; every choice)."""
        a = self.args
        if self.kind == "integers":
            return [a[0], a[1] - 1]
        if self.kind == "normal":
            return [a[0]]
        if self.kind == "choice":
            return list(a)
        return [float(a[0]), float(a[1])]


@dataclass(frozen=True)
class Sweep:
    """A loaded sweep file: everything a worker needs to build any of its runs (plain data,
    no paths: it travels to the workers of a cluster whole)."""

    name: str
    description: str
    where: str
    """The file, for messages."""
    base: dict[str, Any]
    """The base scenario as a plain dict (as read from TOML)."""
    base_label: str
    plant: str | None
    seed: int
    fixed: tuple[tuple[str, Any], ...]
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    draws: tuple[Draw, ...]
    runs_per_point: int
    generator: str | None
    world_params: tuple[tuple[str, Any], ...]
    trajectories: bool
    trajectory_dt_s: float | None
    chunk_runs: int
    digest: str = field(default="")
    """SHA-256 of everything that decides the runs (a resumed sweep must match it)."""

    @property
    def n_runs(self) -> int:
        """The number of runs: grid points x ``runs_per_point``."""
        points = 1
        for _, values in self.grid:
            points *= len(values)
        return points * self.runs_per_point

    @property
    def n_chunks(self) -> int:
        """The number of chunks of ``chunk_runs`` runs (the last may be shorter)."""
        return -(-self.n_runs // self.chunk_runs)

    @property
    def swept_keys(self) -> list[str]:
        """The keys that vary between runs: the grid's, then the draws'."""
        return [k for k, _ in self.grid] + [d.key for d in self.draws]

    def chunk(self, index: int) -> range:
        """The run indices of chunk ``index``."""
        start = index * self.chunk_runs
        return range(start, min(start + self.chunk_runs, self.n_runs))

    def values(self, run: int) -> dict[str, Any]:
        """The swept values of run ``run`` (0 <= run < n_runs), by key."""
        if not 0 <= run < self.n_runs:
            raise IndexError(f"run {run} of a sweep of {self.n_runs}")
        point, _ = divmod(run, self.runs_per_point)
        out: dict[str, Any] = {}
        for key, values in reversed(self.grid):
            point, j = divmod(point, len(values))
            out[key] = copy.deepcopy(values[j])
        out = dict(reversed(list(out.items())))
        if self.draws:
            rng = np.random.default_rng((self.seed, run))
            for draw in self.draws:
                out[draw.key] = draw.sample(rng)
        return out

    def scenario(self, run: int) -> Scenario:
        """The validated scenario of run ``run``; InputError naming the run and the key when
        its combination of values is refused."""
        return _build(self, self.values(run), f"{self.where}: run {run}", f"{self.name}-{run}")


def _build(sweep: Sweep, values: dict[str, Any], where: str, name: str | None = None) -> Scenario:
    """The base with the world, ``[set]`` and ``values`` applied, validated."""
    raw = copy.deepcopy(sweep.base)
    settings = dict(sweep.fixed)
    settings.update(values)
    if sweep.generator is not None:
        from quadfield.world.generators import generate, world_to_scenario_dict

        params = dict(sweep.world_params)
        params.update(
            {k[len(WORLD_PREFIX) :]: v for k, v in settings.items() if k.startswith(WORLD_PREFIX)}
        )
        seed = params.pop("seed", 0)
        try:
            world = generate(sweep.generator, seed, **params)
        except InputError as exc:
            key = WORLD_PREFIX + exc.key if exc.key else "world"
            raise InputError(where, key, exc.problem) from None
        generated = world_to_scenario_dict(world, duration_s=60.0)
        for key in ("obstacles", "start", "goal"):
            raw[key] = generated[key]
    for key, value in settings.items():
        if not key.startswith(WORLD_PREFIX):
            set_key(raw, key, value, where)
    raw["name"] = name or sweep.name
    return scenario_from_dict(raw, where)


def _fail(where: str, key: str | None, problem: str) -> InputError:
    return InputError(where, key, problem)


def _table(value: Any, where: str, key: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise _fail(where, key, f"must be a table, got {brief(value)}")
    return value


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _draw(key: str, spec: Any, where: str) -> Draw:
    """One ``[random]`` entry checked: a table of one distribution and its arguments."""
    name = f"random.{key}"
    if not isinstance(spec, dict) or len(spec) != 1:
        raise _fail(
            where,
            name,
            "must be a table of one distribution, e.g. { uniform = [0.5, 2.0] }; one of: "
            + ", ".join(DISTRIBUTIONS),
        )
    ((kind, args),) = spec.items()
    if kind not in DISTRIBUTIONS:
        raise _fail(
            where, name, f"unknown distribution '{kind}'; use one of: {', '.join(DISTRIBUTIONS)}"
        )
    usage = f"{kind} takes {DISTRIBUTIONS[kind]}"
    if not isinstance(args, list) or not args:
        raise _fail(where, name, usage)
    if kind == "choice":
        if len(args) > MAX_GRID_VALUES:
            raise _fail(where, name, f"more than {MAX_GRID_VALUES} choices")
        return Draw(key, kind, tuple(args))
    if len(args) != 2 or not all(_number(a) for a in args):
        raise _fail(where, name, usage)
    a, b = args
    if kind == "integers":
        if not all(isinstance(v, int) for v in args) or not a < b or not -(2**63) <= a < b <= 2**63:
            raise _fail(where, name, usage + ", both integers within +-2^63")
        return Draw(key, kind, (a, b))
    if not all(math.isfinite(v) and abs(v) <= 1e300 for v in args):
        raise _fail(where, name, usage + ", both finite")
    a, b = float(a), float(b)
    if kind == "normal":
        if not b > 0:
            raise _fail(where, name, usage)
    elif not a < b or (kind == "loguniform" and not a > 0):
        raise _fail(where, name, usage)
    return Draw(key, kind, (a, b))


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=repr)


def parse_sweep(raw: dict[str, Any], where: str, folder: Path | None = None) -> Sweep:
    """A sweep from its TOML table ``raw`` (``where`` names it in errors; a relative ``base``
    path is read from ``folder``). Every key and every swept value is checked: one
    InputError naming the key and the problem otherwise."""
    check_nesting(raw, where)
    for key in raw:
        if key not in TOP_KEYS:
            raise _fail(where, key, f"unknown key; a sweep file takes: {', '.join(TOP_KEYS)}")
    name = raw.get("name", "sweep")
    if (
        not isinstance(name, str)
        or not name
        or len(name) > 100
        or not all(c.isalnum() or c in "-_." for c in name)
    ):
        raise _fail(where, "name", "must be 1-100 letters, digits, '-', '_' or '.'")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise _fail(where, "description", "must be text")
    if "base" not in raw:
        raise _fail(where, "base", "missing: name the base scenario (built-in or a path)")
    base_name = raw["base"]
    if not isinstance(base_name, str) or not base_name:
        raise _fail(where, "base", f"must be a scenario name or path, got {brief(base_name)}")
    target: str | Path = base_name
    if folder is not None and (base_name.endswith(".toml") or "/" in base_name):
        target = folder / base_name
    try:
        base, base_label = read_raw(target)
    except InputError as exc:
        raise _fail(where, "base", exc.message) from None
    plant = raw.get("plant")
    if plant is not None and plant not in ("model", "chain", "mujoco"):
        raise _fail(where, "plant", f"{brief(plant)}: use model, chain or mujoco")
    seed = raw.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**63:
        raise _fail(where, "seed", f"must be an integer in [0, 2^63), got {brief(seed)}")

    fixed = tuple(_table(raw.get("set", {}), where, "set").items())
    grid_raw = _table(raw.get("grid", {}), where, "grid")
    grid = []
    for key, values in grid_raw.items():
        if not isinstance(values, list):
            raise _fail(where, f"grid.{key}", f"must be a list of values, got {brief(values)}")
        if not values:
            raise _fail(where, f"grid.{key}", "an empty grid: list at least one value")
        if len(values) > MAX_GRID_VALUES:
            raise _fail(where, f"grid.{key}", f"more than {MAX_GRID_VALUES} values")
        grid.append((key, tuple(values)))
    random_raw = dict(_table(raw.get("random", {}), where, "random"))
    runs = random_raw.pop("runs", 1)
    if not isinstance(runs, int) or isinstance(runs, bool) or not 1 <= runs <= MAX_RUNS:
        raise _fail(
            where, "random.runs", f"must be an integer in [1, {MAX_RUNS}], got {brief(runs)}"
        )
    draws = tuple(_draw(key, spec, where) for key, spec in random_raw.items())

    world = dict(_table(raw.get("world", {}), where, "world"))
    generator = world.pop("generator", None)
    if world and generator is None:
        raise _fail(where, "world.generator", "missing: name the world generator (quadfield world)")
    if generator is not None:
        from quadfield.world.generators import GENERATORS

        if generator not in GENERATORS:
            raise _fail(
                where,
                "world.generator",
                f"{brief(generator)}: known: {', '.join(sorted(GENERATORS))}",
            )

    output = _table(raw.get("output", {}), where, "output")
    for key in output:
        if key not in OUTPUT_KEYS:
            raise _fail(
                where, f"output.{key}", f"unknown key; [output] takes: {', '.join(OUTPUT_KEYS)}"
            )
    trajectories = output.get("trajectories", False)
    if not isinstance(trajectories, bool):
        raise _fail(where, "output.trajectories", "must be true or false")
    trajectory_dt = output.get("trajectory_dt_s")
    if trajectory_dt is not None and (not _number(trajectory_dt) or not 0 < trajectory_dt <= 1e6):
        raise _fail(
            where, "output.trajectory_dt_s", f"must be a time in s > 0, got {brief(trajectory_dt)}"
        )
    chunk_runs = output.get("chunk_runs", DEFAULT_CHUNK_RUNS)
    if (
        not isinstance(chunk_runs, int)
        or isinstance(chunk_runs, bool)
        or not 1 <= chunk_runs <= MAX_CHUNK_RUNS
    ):
        raise _fail(where, "output.chunk_runs", f"must be an integer in [1, {MAX_CHUNK_RUNS}]")

    # a key swept twice, or swept and set
    seen: dict[str, str] = {}
    for table, keys in (
        ("set", [k for k, _ in fixed]),
        ("grid", [k for k, _ in grid]),
        ("random", [d.key for d in draws]),
    ):
        for key in keys:
            if not isinstance(key, str) or not key:
                raise _fail(where, table, f"{brief(key)} is not a dotted scenario key")
            if key in seen:
                raise _fail(
                    where, f"{table}.{key}", f"also given in [{seen[key]}]: give a key once"
                )
            seen[key] = table
            if key.startswith(WORLD_PREFIX) and generator is None:
                raise _fail(where, f"{table}.{key}", "a world key needs [world] generator = ...")
    for key in world:
        if WORLD_PREFIX + key in seen:
            raise _fail(
                where,
                f"world.{key}",
                f"also given in [{seen[WORLD_PREFIX + key]}]: give a key once",
            )

    sweep = Sweep(
        name=name,
        description=description,
        where=where,
        base=base,
        base_label=base_label,
        plant=plant,
        seed=seed,
        fixed=fixed,
        grid=tuple(grid),
        draws=draws,
        runs_per_point=runs,
        generator=generator,
        world_params=tuple(world.items()),
        trajectories=trajectories,
        trajectory_dt_s=None if trajectory_dt is None else float(trajectory_dt),
        chunk_runs=chunk_runs,
    )
    if sweep.n_runs > MAX_RUNS:
        raise _fail(where, "grid", f"{sweep.n_runs} runs, more than {MAX_RUNS}")
    if trajectories and trajectory_dt is not None:
        fixed = (*fixed, ("output_dt_s", float(trajectory_dt)))
        sweep = _replace(sweep, fixed=fixed)
    _check_values(sweep)
    digest = hashlib.sha256(
        _canonical(
            [
                name,
                base,
                plant,
                seed,
                fixed,
                grid,
                [(d.key, d.kind, d.args) for d in draws],
                runs,
                generator,
                sweep.world_params,
                trajectories,
                trajectory_dt,
                chunk_runs,
            ]
        ).encode()
    ).hexdigest()
    return _replace(sweep, digest=digest)


def _replace(sweep: Sweep, **changes: Any) -> Sweep:
    from dataclasses import replace

    return replace(sweep, **changes)


def _check_values(sweep: Sweep) -> None:
    """Every value of every swept key, each on the base with the others at their first value:
    one InputError naming the swept key (``grid.KEY`` or ``random.KEY``) for the first refused."""
    first = {key: values[0] for key, values in sweep.grid}
    first.update({d.key: d.extremes()[0] for d in sweep.draws})
    try:
        _build(sweep, first, sweep.where)
    except InputError as exc:
        raise _fail(sweep.where, _origin(sweep, exc.key), _problem(exc)) from None
    candidates = [(f"grid.{k}", k, v) for k, values in sweep.grid for v in values[1:]]
    candidates += [(f"random.{d.key}", d.key, v) for d in sweep.draws for v in d.extremes()[1:]]
    checked: set[tuple[str, str]] = set()
    for label, key, value in candidates:
        token = (key, _canonical(value))
        if token in checked:
            continue
        checked.add(token)
        try:
            _build(sweep, {**first, key: value}, sweep.where)
        except InputError as exc:
            raise _fail(sweep.where, label, f"{brief(value)}: {_problem(exc)}") from None


def _origin(sweep: Sweep, key: str | None) -> str | None:
    """The sweep file's key behind a scenario key an error named (``grid.gains.k_a``)."""
    if key is None:
        return "base"
    for table, keys in (
        ("grid", [k for k, _ in sweep.grid]),
        ("random", [d.key for d in sweep.draws]),
        ("set", [k for k, _ in sweep.fixed]),
    ):
        for swept in keys:
            if key == swept or key.startswith(swept + ".") or swept.startswith(key + "."):
                return f"{table}.{swept}"
    return key


def _problem(exc: InputError) -> str:
    return f"{exc.key}: {exc.problem}" if exc.key else exc.problem


def load_sweep(path: str | Path) -> Sweep:
    """The sweep file at ``path`` read and checked (see the module docstring). Raises one
    InputError naming the file, the key and the problem."""
    where = str(path)
    text = read_text(path, where, what="sweep file")
    raw = _parse_toml(text, where)
    return parse_sweep(raw, where, Path(path).resolve().parent)


def cell(value: Any) -> Any:
    """A swept value as a table cell: numbers, text and booleans as they are, anything else
    (a list, a table) as its JSON text."""
    if isinstance(value, bool | str) or _number(value):
        return value
    return json.dumps(value, separators=(",", ":"))


__all__ = ["DISTRIBUTIONS", "Draw", "Sweep", "cell", "load_sweep", "parse_sweep"]
