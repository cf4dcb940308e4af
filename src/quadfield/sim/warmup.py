"""Filling the kernel cache ahead of time: every loop the shipped commands fly, compiled once.

The closed loop is compiled once per combination of stage records (``sim.compile``): the
plant, the sensor, the planner, the controller and its limits; the sampled loop's tick (the
MuJoCo plant, design §5.3) once per combination too. ``quadfield paper`` flies field guidance
with exact sensing on the model and chain plants (design §5.7) and the Gazebo set-up on MuJoCo
(design §5.8); ``quadfield run`` flies any scenario on any plant, with field guidance on exact
or laser sensing (design §10) or with tracking guidance (design §3.7). A first run of each
compiles for 10–60 s on a small machine; ``warm_up`` flies a 10 ms run of every such
combination so that the commands afterwards load every loop from the cache.

``python -m quadfield.sim.warmup`` (what ``make setup`` runs) does it in two worker processes,
prints a line per combination with its time, and leaves a stamp in the cache folder: run again
on the same source, numba and Python, it does nothing (``--force`` warms up regardless).

Numba's cache index is one file per function, rewritten whole on every save, so two processes
that compile specializations of the same function at once can lose each other's entries; the
workers here take a lock around each save.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, NamedTuple

from quadfield.sim.status import Plant

try:
    import fcntl
except ImportError:  # not POSIX: no lock, so one worker
    fcntl = None  # type: ignore[assignment]

PLANTS = (Plant.MODEL.value, Plant.CHAIN.value, Plant.MUJOCO.value)
"""The plants the combinations are flown on."""
COMPILED_PLANTS = (Plant.MODEL.value, Plant.CHAIN.value)
"""The plants of the compiled loop, flown with every guidance of ``GUIDANCE`` (the MuJoCo plant
flies the model's controller, sampled, from Python: ``SETUPS``)."""
SCENARIO = "report-sim1"
"""The built-in scenario flown (its obstacles, vehicle and gains give the record types)."""
SHORT = ("duration_s=0.01", "output_dt_s=0.01")
"""A run of 10 steps at dt = 1 ms: enough to compile and to call every stage."""
TRACKING = (
    'guidance="tracking"',
    'tracking.reference.type="hold"',
    "tracking.reference.position_m=[7.0, 7.0, 7.0]",
    "tracking.reference.yaw_rad=0.0",
    "tracking.poles_position=[-1.0, -1.5, -2.0, -2.5]",
    "tracking.poles_yaw=[-2.0, -3.0]",
)
"""Tracking guidance (a hold reference; every reference type shares one record type)."""
GUIDANCE: dict[str, tuple[str, ...]] = {
    "field guidance, laser sensing": ('sensing="laser"',),
    "field guidance, exact sensing": (),
    "tracking guidance": TRACKING,
}
"""The guidance and sensing combinations, as overrides of ``SCENARIO`` (the costliest first,
so that two workers finish together)."""
LIMITS = (
    "saturation.thrust_min_N=1.0",
    "saturation.thrust_max_N=20.0",
    "saturation.torque_max_N_m=15.0",
)
"""The authors' thrust and torque limits (their values do not matter, their records do)."""
SETUPS: dict[str, tuple[str, tuple[str, ...]]] = {
    "mujoco plant, the Gazebo set-up, finite differences": (
        Plant.MUJOCO.value,
        ('sensing="laser"', *LIMITS, 'controller.derivatives="finite_difference"'),
    ),
    "mujoco plant, the Gazebo set-up": (Plant.MUJOCO.value, ('sensing="laser"', *LIMITS)),
    "model plant, the Gazebo set-up": (Plant.MODEL.value, ('sensing="laser"', *LIMITS)),
    "mujoco plant, laser sensing": (Plant.MUJOCO.value, ('sensing="laser"',)),
    "mujoco plant, exact sensing with limits": (Plant.MUJOCO.value, LIMITS),
    "mujoco plant, exact sensing": (Plant.MUJOCO.value, ()),
    "mujoco plant, tracking guidance": (Plant.MUJOCO.value, TRACKING),
    "model plant, a physical vehicle, rotor level": (
        Plant.MODEL.value,
        ('vehicle.preset="report-physical"',),
    ),
    "model plant, a physical vehicle, laser sensing": (
        Plant.MODEL.value,
        ('vehicle.preset="report-physical"', 'sensing="laser"'),
    ),
    "model plant, disturbances": (Plant.MODEL.value, ("disturbances.delay_s=0.01",)),
}
"""The other loops the shipped commands fly, by label: (plant, overrides of ``SCENARIO``): the
Gazebo built-ins and ``paper``'s Gazebo half on MuJoCo (design §5.8), ``run --plant
mujoco`` of the report's scenarios, a physical vehicle's rotor-level loop with its limited
field (design §7.4, §7.6) and the disturbed plant of ``robustness`` (design §7.7)."""
BATCHES: dict[str, tuple[str, ...]] = {
    "sweep batch, field guidance, exact sensing": (),
    "sweep batch, a physical vehicle, rotor level": ('vehicle.preset="report-physical"',),
}
"""The batch kernels (``sim.batch``) of the shipped sweeps (``sweeps/``: Sim 1's gains, and
forests crossed by a physical vehicle), by label: overrides of ``SCENARIO`` on the model
plant."""
WORKERS = 2
"""Worker processes (the development machine has two cores)."""
LOCK_NAME = ".save.lock"
"""Lock file, in the cache folder, that the workers hold while numba saves an entry."""


class Combination(NamedTuple):
    """One loop specialization to compile: a plant and a guidance/sensing combination."""

    label: str
    """For the progress lines: "model plant, field guidance, exact sensing"."""
    plant: str
    """ "model" or "chain"."""
    overrides: tuple[str, ...]
    """``--set`` overrides of ``SCENARIO`` (``SHORT`` included)."""
    batch: bool = False
    """Fly it through the batch kernel of sweeps (``sim.batch``) instead of ``simulate``."""


def combinations(plants: Sequence[str] = PLANTS) -> list[Combination]:
    """Every combination ``warm_up`` flies for ``plants`` (each a run of 0.01 s at the
    scenario's dt of 1 ms): every guidance of ``GUIDANCE`` on the compiled loop's plants, the
    ``SETUPS`` of the plants named, the costliest first."""
    compiled = [
        Combination(f"{plant} plant, {name}", plant, (*SHORT, *overrides))
        for name, overrides in GUIDANCE.items()
        for plant in plants
        if plant != Plant.MUJOCO.value  # it flies the sampled loop: ``SETUPS``
    ]
    others = [
        Combination(label, plant, (*SHORT, *overrides))
        for label, (plant, overrides) in SETUPS.items()
        if plant in plants
    ]
    batches = [
        Combination(label, Plant.MODEL.value, (*SHORT, *overrides), batch=True)
        for label, overrides in BATCHES.items()
        if Plant.MODEL.value in plants
    ]
    return batches + others[:3] + compiled + others[3:]  # the costliest first


def _cache_folder() -> Path | None:
    """The folder numba caches kernels in for this process (None: the compiler is disabled,
    nothing is cached)."""
    import quadfield  # noqa: F401  (sets NUMBA_CACHE_DIR)

    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return None
    folder = os.environ.get("NUMBA_CACHE_DIR")
    return Path(folder) if folder else None


def _stamp(folder: Path) -> Path:
    """The stamp of a finished warm-up in ``folder``: named by the package's source digest,
    the numba and the Python versions (a new numba reads no entry of an older one)."""
    from importlib.metadata import version

    from quadfield._jit_cache import source_digest

    py = f"{sys.version_info.major}{sys.version_info.minor}"
    return folder / f"warm-{source_digest()}-numba{version('numba')}-py{py}.stamp"


def _sources_newest_mtime() -> float:
    """The newest modification time (s since the epoch) of the package's ``.py`` files:
    numba's index entries are valid only for the source times they were saved with."""
    from quadfield._jit_cache import PACKAGE_DIR

    return max(path.stat().st_mtime for path in PACKAGE_DIR.rglob("*.py"))


def is_warm(folder: Path) -> bool:
    """Whether a warm-up finished in ``folder`` for this source, numba and Python: its stamp
    is there, its modification time (s since the epoch) no older than any source file's."""
    try:
        return _stamp(folder).stat().st_mtime >= _sources_newest_mtime()
    except OSError:
        return False


def _mark_warm(folder: Path) -> None:
    """Leave the stamp of a finished warm-up in ``folder`` (older stamps removed)."""
    for old in folder.glob("warm-*.stamp"):
        with contextlib.suppress(OSError):
            old.unlink()
    _stamp(folder).touch()


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """Hold the lock file ``LOCK_NAME`` in ``folder`` (created if need be)."""
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock


def _lock_cache_saves() -> None:
    """In a worker: make every numba cache save (read the index, add the entry, write both)
    hold the lock, so that two workers never write one index at once."""
    from numba.core import caching

    folder = _cache_folder()
    if folder is None:
        return
    save = caching.IndexDataCacheFile.save

    def locked_save(self: Any, key: Any, data: Any) -> None:
        with _locked(folder):
            save(self, key, data)

    caching.IndexDataCacheFile.save = locked_save  # type: ignore[method-assign]


class WarmUpError(RuntimeError):
    """A warm-up run failed; the message names the combination and the error, on one line."""


def _fly(combo: Combination) -> float:
    """In a worker: load and simulate ``combo``, and turn a laser run's first scan into the
    world frame as its figures do (a kernel called from Python); returns the wall time (s).
    Any error comes back as a WarmUpError (some errors cannot cross between processes)."""
    start = time.perf_counter()
    try:
        from quadfield.scenario.loader import load_scenario
        from quadfield.sim.simulation import simulate

        scenario = load_scenario(SCENARIO, list(combo.overrides))
        if combo.batch:
            from quadfield.sim.batch import run_batch

            run_batch([scenario, scenario], combo.plant)
            return time.perf_counter() - start
        result = simulate(scenario, combo.plant)
        if result.scans is not None and len(result.scans.t):
            result.scans.hits_W(0)
    except Exception as exc:
        text = " ".join(str(exc).split())
        raise WarmUpError(f"{combo.label}: {type(exc).__name__}: {text}") from None
    return time.perf_counter() - start


def warm_up(
    plants: Sequence[str] = PLANTS,
    progress: Callable[[str, float], None] | None = None,
    workers: int = WORKERS,
) -> list[tuple[str, float]]:
    """Compile and cache the loop of every combination of ``plants`` × (field guidance with
    exact sensing, with laser sensing, tracking guidance) by a 10 ms run of each, in
    ``workers`` processes (one where file locks are missing). ``progress(label, seconds)`` is called as each one finishes (its
    wall time in s, compilation included). Returns the (label, seconds) pairs in the order
    they finished. Raises WarmUpError (naming the combination) when a run fails."""
    combos = combinations(plants)
    if fcntl is None:
        workers = 1
    done: list[tuple[str, float]] = []
    context = mp.get_context("spawn")  # a fresh interpreter: nothing compiled, nothing forked
    with ProcessPoolExecutor(
        max_workers=max(1, min(workers, len(combos))),
        mp_context=context,
        initializer=_lock_cache_saves,
    ) as pool:
        futures = {pool.submit(_fly, combo): combo for combo in combos}
        try:
            for future in as_completed(futures):
                seconds = future.result()
                done.append((futures[future].label, seconds))
                if progress is not None:
                    progress(futures[future].label, seconds)
        except BaseException:  # the runs not started yet are not started
            for future in futures:
                future.cancel()
            raise
    return done


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m quadfield.sim.warmup [--force]``: warm the cache unless a warm-up of this
    source finished there already; prints one line per combination with its wall time (s).
    Returns the exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args not in ([], ["--force"]):
        print("usage: python -m quadfield.sim.warmup [--force]", file=sys.stderr)
        return 2
    folder = _cache_folder()
    if folder is None:
        print("kernel cache: the compiler is disabled (NUMBA_DISABLE_JIT), nothing to warm up")
        return 0
    if not args and is_warm(folder):
        print(f"kernel cache: warm already ({folder})")
        return 0
    n = len(combinations())
    print(f"kernel cache: compiling {n} loops into {folder} ({WORKERS} processes)", flush=True)
    start = time.perf_counter()

    def say(label: str, seconds: float) -> None:
        print(f"  {label:<45} {seconds:6.1f} s", flush=True)

    try:
        warm_up(progress=say)
    except WarmUpError as exc:
        print(f"error: kernel cache warm-up failed: {exc}", file=sys.stderr)
        return 1
    _mark_warm(folder)
    print(f"kernel cache: warm ({time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
