"""quadfield benchmark: rendering a flight's 3D video (``quadfield video``).

Run with ``.venv/bin/python benchmarks/video.py``. Flies ``report-sim1`` (eq. 4, 60 s; once with
exact sensing, once with the 360-ray laser so that rays are drawn) and measures, at 1280 x 720
unless told otherwise:

* per frame, the median over ``--frames`` frames of each stage: building the scene (the pose,
  the camera, ``update_scene`` and the path and ray decorations), OpenGL rendering
  (``mjr_render``), reading the pixels back (``mjr_readPixels`` and the vertical flip), and
  handing the frame to ffmpeg (the pipe write: ffmpeg encodes in its own process, so this is
  the time the renderer waits on the encoder);
* end to end, ``render_video`` of ``--seconds`` s of flight at 30 fps (frames per second of
  wall time, the median of ``--repeat`` videos), for the follow and the overview camera.

The target is 10 frames/s end to end at 1280 x 720 (issue target); the script prints a table,
writes JSON to ``benchmarks/results/video.json`` and exits 0 whatever it says (shared machines
are noisy). The OpenGL backend is what ``quadfield video`` picks (``MUJOCO_GL`` respected):
on a machine without a GPU that is Mesa's software rasterizer.

Options::

    --repeat N      videos per end-to-end row (default 3)
    --frames N      frames per stage row (default 60)
    --seconds S     flight seconds per video (default 5)
    --width W --height H
    --json PATH     where to write the JSON
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from run import git_revision, machine_info  # noqa: E402  (benchmarks/run.py, beside this script)

TARGET_FPS = 10.0
"""Fewest frames per second of wall time at 1280 x 720 (issue target)."""


def flights() -> dict[str, Any]:
    """The Results rendered: report-sim1 with exact sensing and with the 360-ray laser."""
    from quadfield.scenario.loader import load_scenario
    from quadfield.sim.simulation import simulate

    return {
        "exact": simulate(load_scenario("report-sim1"), "model"),
        "laser": simulate(load_scenario("report-sim1", ["sensing='laser'"]), "model"),
    }


def stage_times(result: Any, camera: str, frames: int, width: int, height: int) -> dict:
    """Median milliseconds per frame of each stage (see the module's docstring)."""
    import imageio_ffmpeg
    import mujoco
    import numpy as np

    from quadfield.viz.video import FlightScene

    stages: dict[str, list[float]] = {"scene": [], "render": [], "read": [], "encode": []}
    with tempfile.TemporaryDirectory() as tmp, FlightScene(result, width, height) as scene:
        writer = imageio_ffmpeg.write_frames(
            str(Path(tmp) / "v.mp4"), (width, height), fps=30, codec="libx264",
            pix_fmt_out="yuv420p", quality=None, macro_block_size=2, ffmpeg_log_level="error",
            output_params=["-preset", "veryfast", "-crf", "20"],
        )  # fmt: skip
        writer.send(None)
        r = scene.renderer
        buffer = np.empty((height, width, 3), dtype=np.uint8)
        t_end = float(scene.flight.t[-1])
        for k in range(frames + 3):
            t = (k + 0.5) / (frames + 3) * t_end
            began = time.perf_counter()
            scene.pose(t)
            scene.aim(t, camera)
            r.update_scene(scene.data, scene.camera)
            scene.decorate(t)
            built = time.perf_counter()
            mujoco.mjr_render(r._rect, r.scene, r._mjr_context)
            rendered = time.perf_counter()
            mujoco.mjr_readPixels(buffer, None, r._rect, r._mjr_context)
            frame = np.flipud(buffer).copy()
            read = time.perf_counter()
            writer.send(frame)
            sent = time.perf_counter()
            if k >= 3:  # the first frames warm the caches
                stages["scene"].append(built - began)
                stages["render"].append(rendered - built)
                stages["read"].append(read - rendered)
                stages["encode"].append(sent - read)
        writer.close()
    return {name: 1e3 * statistics.median(v) for name, v in stages.items()}


def end_to_end(result: Any, camera: str, seconds: float, repeat: int, width: int, height: int):
    """Frames per second of wall time of ``render_video`` over ``seconds`` s of flight."""
    from quadfield.sim.result import Result
    from quadfield.viz.video import render_video

    keep = result.rows[:, 0] <= seconds
    clip = Result(result.scenario, result.plant, result.rows[keep], result.metrics, result.scans)
    samples, frames = [], 0
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            began = time.perf_counter()
            info = render_video(clip, Path(tmp) / "v.mp4", camera, 1.0, 30.0, width, height)
            samples.append(info.frames / (time.perf_counter() - began))
            frames = info.frames
    return {"frames": frames, "fps": statistics.median(samples), "samples": samples}


def main() -> int:
    """Measure, print the table, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--json", type=Path, default=HERE / "results" / "video.json")
    args = parser.parse_args()
    from quadfield.viz.video import gl_backend

    backend = gl_backend()
    machine = machine_info()
    runs = flights()
    rows = []
    for sensing, result in runs.items():
        for camera in ("follow", "overview"):
            print(f"  {sensing} {camera} ...", file=sys.stderr, flush=True)
            stages = stage_times(result, camera, args.frames, args.width, args.height)
            whole = end_to_end(result, camera, args.seconds, args.repeat, args.width, args.height)
            rows.append({"sensing": sensing, "camera": camera, "stage_ms": stages, **whole})
    print(
        f"rendering report-sim1 at {args.width} x {args.height}, MUJOCO_GL={backend} "
        f"(median ms per frame; end to end: frames per second of wall time, "
        f"median of {args.repeat} videos of {args.seconds:g} s at 30 fps)"
    )
    print(f"{'sensing':>8} {'camera':>9} {'scene':>7} {'render':>7} {'read':>7} {'encode':>7}"
          f" {'frames/s':>9}")  # fmt: skip
    for row in rows:
        ms = row["stage_ms"]
        verdict = "pass" if row["fps"] >= TARGET_FPS else "FAIL"
        print(
            f"{row['sensing']:>8} {row['camera']:>9} {ms['scene']:7.1f} {ms['render']:7.1f} "
            f"{ms['read']:7.1f} {ms['encode']:7.1f} {row['fps']:9.1f}  {verdict} "
            f"(target >= {TARGET_FPS:g})"
        )
    report = {
        "when": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "git": git_revision(),
        "machine": {**machine, "load_average_end": list(os.getloadavg())},
        "backend": backend,
        "gl_renderer": _gl_renderer(),
        "size": [args.width, args.height],
        "target_fps": TARGET_FPS,
        "rows": rows,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.json} (1-min load average {os.getloadavg()[0]:.2f})")
    return 0


def _gl_renderer() -> str | None:
    """The OpenGL renderer string (``GL_RENDERER``: llvmpipe is Mesa's software one)."""
    try:
        import mujoco
        from OpenGL import GL

        model = mujoco.MjModel.from_xml_string("<mujoco/>")
        with mujoco.Renderer(model, 16, 16):
            name = GL.glGetString(GL.GL_RENDERER)
        return name.decode() if isinstance(name, bytes) else None
    except Exception:  # the figure is informative only
        return None


if __name__ == "__main__":
    sys.exit(main())
