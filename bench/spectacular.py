"""SpectacularAI recordings: the SDK's VIO on a synthesised recording, against the truth.

  ./run --spectacularai python bench/spectacular.py [--frames 150] [--demo-main DIR] [--demo-sai DIR]

1. A phone walked through the demo room (capture4d.demo.walk), written as a SpectacularAI
   recording (video, IMU with phone-grade noise and bias, calibration) and read by
   view_ingest's code (capture4d.views.spectacular.ingest): frames tracked, VIO time, and
   the camera error against the truth after the registration's yaw + translation fit
   (fit_yaw_translation; and with scale, to show the VIO's scale).
2. With --demo-main/--demo-sai: the camera and body errors of two finished demo runs (the
   default phones, and demo.phone_format: spectacular) from their eval.json, side by side.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from capture4d.demo.walk import write_walk
from capture4d.geometry import rot_z, rotation_angle_deg
from capture4d.views.register import fit_yaw_translation
from capture4d.views.spectacular import ingest


def walk(frames: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        _, truth = write_walk(Path(tmp), frames)
        written = time.perf_counter() - start
        result = ingest(tmp, "bench", "walk", 0.0)
    report, samples = result["report"], result["trajectory"]["frames"]
    frame = np.array([s["frame"] for s in samples])
    vio = np.array([s["c2w"] for s in samples])
    print(f"recording: {frames} frames written in {written:.1f} s; {report['sdk']}: tracked {report['tracked']} "
          f"({100 * report['tracked_ratio']:.1f} %) in {report['vio_seconds']:.1f} s; status {report['status']}")
    for with_scale in (False, True):
        scale, yaw, shift = fit_yaw_translation(vio[:, :3, 3], truth[frame, :3, 3], vio[:, :3, :3],
                                                truth[frame, :3, :3], with_scale=with_scale)
        error = np.linalg.norm(scale * vio[:, :3, 3] @ rot_z(yaw).T + shift - truth[frame, :3, 3], axis=1)
        angle = rotation_angle_deg(rot_z(yaw) @ vio[:, :3, :3], truth[frame, :3, :3])
        print(f"  yaw + translation{' + scale' if with_scale else ''}: scale {scale:.4f}, centre error median "
              f"{100 * np.median(error):.2f} cm, max {100 * error.max():.2f} cm; rotation median {np.median(angle):.2f} "
              f"deg, max {angle.max():.2f} deg")


def demos(main: Path, sai: Path) -> None:
    runs = {"canonical phones": main, "SpectacularAI phones": sai}
    evals = {name: json.loads((path / "results/demo/seq0/eval.json").read_text()) for name, path in runs.items()}
    keys = sorted({k for e in evals.values() for k, v in e.items() if isinstance(v, (int, float))})
    print(f"{'eval.json':40s}" + "".join(f"{name:>24s}" for name in runs))
    for key in keys:
        print(f"{key:40s}" + "".join(f"{evals[name].get(key, float('nan')):24.4f}" for name in runs))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--demo-main", type=Path)
    parser.add_argument("--demo-sai", type=Path)
    args = parser.parse_args()
    walk(args.frames)
    if args.demo_main and args.demo_sai:
        demos(args.demo_main, args.demo_sai)
