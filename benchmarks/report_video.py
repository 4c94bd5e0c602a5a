"""Benchmark: what the report's motion video costs the experiment (`make demo` may grow by at
most 30 % with it).

Runs ``ilc-experiment`` (the `make demo` command: ROS mode, default scenario, unless told
otherwise) alternately with and without ``--no-video``, ``--runs`` times each, in fresh output
directories, and reports the median wall time of each, their ratio, and the video's own figures
from the runs with video (frames, frame rate, wall time of the render process, file sizes).
Alternating makes load changes on the machine hit both alike.

Usage: ``python benchmarks/report_video.py [--runs 2] [--mode ros|offline] [--scenario NAME]
[--json PATH] [-- EXTRA ilc-experiment ARGS]``
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_once(mode: str, scenario: str | None, video: bool, extra: list[str], out: Path
             ) -> dict:
    cmd = [sys.executable, "-m", "ilc_experiment.experiment", "--mode", mode, "--out", str(out)]
    if scenario:
        cmd += ["--scenario", scenario]
    if not video:
        cmd.append("--no-video")
    t0 = time.monotonic()
    proc = subprocess.run(cmd + extra, capture_output=True, text=True, timeout=900)
    wall = time.monotonic() - t0
    if proc.returncode != 0:
        raise SystemExit(f"ilc-experiment failed (exit {proc.returncode}):\n"
                         f"{(proc.stdout + proc.stderr)[-2000:]}")
    rec = {"video": video, "wall_s": wall}
    page = (out / "report.html").read_text()
    m = re.search(r"(\d+) frames at ([\d.]+) frames/s, (\d+)x(\d+) px, .*? in ([\d.]+) s of "
                  r"wall time", page)
    if video:
        if not m:
            raise SystemExit("the report has no video: " + "; ".join(
                re.findall(r"id='motion-note'>(.*?)<", page)))
        rec.update(frames=int(m.group(1)), fps=float(m.group(2)),
                   frame_px=f"{m.group(3)}x{m.group(4)}", render_s=float(m.group(5)),
                   animation_kb=sum(p.stat().st_size for p in out.glob("motion.*")) / 1024,
                   filmstrip_kb=(out / "filmstrip.png").stat().st_size / 1024)
    rec["report_kb"] = (out / "report.html").stat().st_size / 1024
    return rec


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    extra = args[args.index("--") + 1:] if "--" in args else []
    args = args[:args.index("--")] if "--" in args else args
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=2)
    p.add_argument("--mode", choices=("ros", "offline"), default="ros")
    p.add_argument("--scenario", default=None)
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args(args)
    recs = []
    with tempfile.TemporaryDirectory(prefix="ilc-bench-video-") as tmp:
        for i in range(a.runs):
            for video in (False, True):
                out = Path(tmp) / f"{i}_{'video' if video else 'novideo'}"
                recs.append(run_once(a.mode, a.scenario, video, extra, out))
                print(f"run {i} {'with' if video else 'without'} video: "
                      f"{recs[-1]['wall_s']:.1f} s", flush=True)
    without = statistics.median(r["wall_s"] for r in recs if not r["video"])
    with_v = [r for r in recs if r["video"]]
    median_with = statistics.median(r["wall_s"] for r in with_v)
    result = {
        "mode": a.mode, "scenario": a.scenario or "default", "runs": a.runs,
        "median_wall_s_without_video": without, "median_wall_s_with_video": median_with,
        "ratio": median_with / without,
        "median_render_s": statistics.median(r["render_s"] for r in with_v),
        "frames": with_v[-1]["frames"], "fps": with_v[-1]["fps"],
        "frame_px": with_v[-1]["frame_px"], "animation_kb": with_v[-1]["animation_kb"],
        "filmstrip_kb": with_v[-1]["filmstrip_kb"], "report_kb": with_v[-1]["report_kb"],
        "runs_detail": recs,
    }
    print()
    print(f"{'':28} {'without video':>14} {'with video':>12} {'ratio':>7}")
    print(f"{'median wall time [s]':28} {without:>14.2f} {median_with:>12.2f} "
          f"{result['ratio']:>7.3f}")
    print(f"video: {result['frames']} frames at {result['fps']:g} frames/s, {result['frame_px']} "
          f"px, render process {result['median_render_s']:.2f} s (median); animation "
          f"{result['animation_kb']:.0f} kB, filmstrip {result['filmstrip_kb']:.0f} kB, "
          f"report.html {result['report_kb']:.0f} kB")
    print(json.dumps({k: v for k, v in result.items() if k != "runs_detail"}))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
