"""Live-view benchmark: what the Foxglove server costs a live run flown as fast as possible.

For each case the same flight is timed three ways, in this process, after one warm-up each:

- ``offline``: ``quadfield.simulate(scenario, plant)``;
- ``live``: a ``LiveRun`` on a ``Pacer`` at speed "as fast as possible", no viewer;
- ``live_view``: the same with a ``LiveView`` as the pacer's viewer and one WebSocket client
  (Foxglove protocol, its own thread) subscribed to every channel, reading every message;
- ``live_view_slices``: the same with both rate limits lifted to 1 kHz, so the view publishes
  after every pacing slice (the pacer delivers once a slice, 20 ms of wall time: about 50 Hz).

Rows: medians of ``--repeat`` samples (s), the ratios ``live_view / offline`` (target <= 2)
and ``live_view / live``, and the view's own cost: one forced ``publish`` (every channel
encoded and sent to the client) and one throttled call (the path point only), in microseconds,
with the publication rate that would spend 10 % of a core on it.

Run: ``.venv/bin/python benchmarks/live.py [--repeat N] [--quick] [--json PATH]``; writes
``benchmarks/results/live.json``. Shared machines are noisy: it exits 0 whatever the targets
say.
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import json
import math
import statistics
import struct
import sys
import threading
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"

CASES: dict[str, tuple[str, str, list[str], float]] = {
    "sim1_model_exact": ("report-sim1", "model", [], 60.0),
    "sim3_model_ring": ("report-sim3", "model", ['sensing="laser"'], 60.0),
    "sim3_model_block": (
        "report-sim3",
        "model",
        ['sensing="laser"', 'laser.preset="authors"'],
        60.0,
    ),
    "sim1_mujoco_exact": ("report-sim1", "mujoco", [], 20.0),
}
"""name: (scenario, plant, overrides, duration (s))."""
TARGET_RATIO = 2.0
"""Live with the server and one client, as fast as possible: at most this times offline."""


class Client:
    """A Foxglove WebSocket client on its own thread: subscribes to every advertised channel
    and counts what it receives."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.messages = 0
        self.bytes = 0
        self.ready = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._main()), daemon=True)
        self._thread.start()
        if not self.ready.wait(10.0):
            raise RuntimeError("the client did not connect")

    async def _main(self) -> None:
        import websockets

        async with websockets.connect(
            f"ws://127.0.0.1:{self.port}", subprotocols=["foxglove.sdk.v1"], max_size=2**26
        ) as ws:
            next_id = 1
            self.ready.set()
            while not self._stop.is_set():
                try:
                    msg = await asyncio.wait_for(ws.recv(), 0.05)
                except TimeoutError:
                    continue
                if isinstance(msg, str):
                    m = json.loads(msg)
                    if m.get("op") == "advertise":
                        subs = []
                        for ch in m["channels"]:
                            subs.append({"id": next_id, "channelId": ch["id"]})
                            next_id += 1
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif msg[0] == 1:
                    struct.unpack_from("<IQ", msg, 1)
                    self.messages += 1
                    self.bytes += len(msg)

    def close(self) -> None:
        """Disconnect and end the thread."""
        self._stop.set()
        self._thread.join(5.0)


def _scenario(case: str) -> tuple[Any, str]:
    import quadfield

    name, plant, overrides, duration = CASES[case]
    sc = quadfield.load_scenario(name, [*overrides, f"duration_s={duration}"])
    return sc, plant


def _fly_live(sc: Any, plant: str, view: Any = None, view_hz: float = 30.0) -> tuple[float, Any]:
    """Wall time (s) of one live flight as fast as possible (the viewer called at most
    ``view_hz`` a wall second), and the run."""
    from quadfield.live.runner import LiveRun, Pacer

    live = LiveRun(sc, plant)
    pacer = Pacer(live, view_hz=view_hz)
    pacer.set_speed(math.inf)
    if view is not None:
        pacer.viewers.append(view.publish)
    gc.collect()
    t = time.perf_counter()
    pacer.start()
    while not live.done:
        time.sleep(0.0005)
    wall = time.perf_counter() - t
    pacer.stop()
    return wall, live


def measure(case: str, repeat: int) -> dict[str, Any]:
    """The rows of one case (see the module's text)."""
    import quadfield
    from quadfield.live.foxglove_view import LiveView

    sc, plant = _scenario(case)
    quadfield.simulate(sc, plant)  # warm-up: compiled loops loaded
    _fly_live(sc, plant)
    offline, live, live_view = [], [], []
    with LiveView(port=0) as view:
        client = Client(view.port)
        time.sleep(0.3)
        _fly_live(sc, plant, view)
        for _ in range(repeat):
            gc.collect()
            t = time.perf_counter()
            quadfield.simulate(sc, plant)
            offline.append(time.perf_counter() - t)
            live.append(_fly_live(sc, plant)[0])
            wall, run = _fly_live(sc, plant, view)
            live_view.append(wall)
        published = view.published
        # both limits lifted: a publication after every pacing slice
        with LiveView(port=0, max_rate_hz=1000.0) as fast:
            fast_client = Client(fast.port)
            time.sleep(0.3)
            _fly_live(sc, plant, fast, 1000.0)
            live_view_slices = [_fly_live(sc, plant, fast, 1000.0)[0] for _ in range(repeat)]
            published_slices = fast.published
            fast_client.close()
        # the view's own cost, on a snapshot of this flight (its scan included)
        snap = run.snapshot()
        n = 200
        scans = [snap.scan._replace(t_s=snap.scan.t_s + i) for i in range(n)] if snap.scan else None
        t = time.perf_counter()
        for i in range(n):  # a new scan each time: the worst case
            view.publish(snap._replace(scan=scans[i] if scans else None), force=True)
        forced_us = (time.perf_counter() - t) / n * 1e6
        t = time.perf_counter()
        for _ in range(20 * n):
            view.publish(snap)
        throttled_us = (time.perf_counter() - t) / (20 * n) * 1e6
        time.sleep(0.3)
        received, received_bytes = client.messages, client.bytes
        client.close()
    med = {
        k: statistics.median(v)
        for k, v in (("offline", offline), ("live", live), ("live_view", live_view))
    }
    return {
        "scenario": sc.name,
        "plant": plant,
        "duration_s": sc.duration_s,
        "offline_s": med["offline"],
        "live_s": med["live"],
        "live_view_s": med["live_view"],
        "ratio_live_view_offline": med["live_view"] / med["offline"],
        "ratio_live_view_live": med["live_view"] / med["live"],
        "live_view_slices_s": statistics.median(live_view_slices),
        "ratio_live_view_slices_offline": statistics.median(live_view_slices) / med["offline"],
        "publications_slices": published_slices,
        "target_ratio": TARGET_RATIO,
        "publish_forced_us": forced_us,
        "publish_throttled_us": throttled_us,
        "rate_for_10pct_core_hz": 0.1 / (forced_us * 1e-6),
        "publications_during_timing": published,
        "client_messages": received,
        "client_bytes": received_bytes,
        "samples": {"offline": offline, "live": live, "live_view": live_view},
    }


def main(argv: list[str] | None = None) -> int:
    """Measure every case, print a table, write the JSON; always exits 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="samples per row (default 5)")
    parser.add_argument("--quick", action="store_true", help="3 samples, the model cases only")
    parser.add_argument("--json", type=Path, default=RESULTS / "live.json", help="output JSON")
    args = parser.parse_args(argv)
    repeat = 3 if args.quick else max(1, args.repeat)
    cases = [c for c in CASES if not (args.quick and "mujoco" in c)]
    rows = {}
    print(f"{'case':<20} {'offline s':>10} {'live s':>8} {'+view s':>8} {'ratio':>6} "
          f"{'slices s':>8} {'ratio':>6} {'publish us':>10} {'throttled us':>12}")  # fmt: skip
    for case in cases:
        r = rows[case] = measure(case, repeat)
        ok = "ok" if r["ratio_live_view_offline"] <= TARGET_RATIO else "OVER"
        print(
            f"{case:<20} {r['offline_s']:>10.4f} {r['live_s']:>8.4f} {r['live_view_s']:>8.4f} "
            f"{r['ratio_live_view_offline']:>6.2f} {r['live_view_slices_s']:>8.4f} "
            f"{r['ratio_live_view_slices_offline']:>6.2f} {r['publish_forced_us']:>10.0f} "
            f"{r['publish_throttled_us']:>12.2f}  {ok}",
            flush=True,
        )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"python": sys.version.split()[0], "rows": rows}, indent=2))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
