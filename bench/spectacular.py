"""SpectacularAI recordings: the SDK's VIO on a synthesised recording, against the truth.

  ./run --spectacularai python bench/spectacular.py [--frames 150]
  ./run python bench/spectacular.py --demo-main DIR --demo-sai DIR

1. A phone walked through the demo room (tests/spectacular_walk.py), written as a SpectacularAI
   recording (video, IMU with phone-grade noise and bias, calibration) and read by
   view_ingest's code (capture4d.views.spectacular.ingest): frames tracked, VIO time, and
   the camera error against the truth after the registration's yaw + translation fit
   (fit_yaw_translation; and with scale, to show the VIO's scale).
2. With --demo-main/--demo-sai: two demo runs (the default phones, and demo.phone_format:
   spectacular) side by side: refine_cameras' cameras against the truth, and, where both
   have finished, every figure of their eval.json (cameras after contact alignment, body).
"""

from __future__ import annotations

import argparse
import tempfile
import time
import sys
from pathlib import Path

import numpy as np

from capture4d.geometry import fit_yaw_translation, rot_z, rotation_angle_deg
from capture4d.human.evaluate import camera_errors
from capture4d.io import read_json, read_npz
from capture4d.views import VIEWS
from capture4d.views.frames import sensor_to_upright
from capture4d.views.spectacular import ingest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the generated walk the test uses too
from spectacular_walk import write_walk  # noqa: E402


def walk(frames: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        _, truth = write_walk(Path(tmp), frames)
        written = time.perf_counter() - start
        result = ingest(tmp, "bench", "walk", 0.0)
    report, samples = result["report"], result["trajectory"]["frames"]
    frame = np.array([s["frame"] for s in samples])
    vio = np.array([s["c2w"] for s in samples])
    print(
        f"recording: {frames} frames written in {written:.1f} s; {report['sdk']}: tracked {report['tracked']} "
        f"({100 * report['tracked_ratio']:.1f} %) in {report['vio_seconds']:.1f} s; status {report['status']}"
    )
    for with_scale in (False, True):
        scale, yaw, shift = fit_yaw_translation(
            vio[:, :3, 3], truth[frame, :3, 3], vio[:, :3, :3], truth[frame, :3, :3], with_scale=with_scale
        )
        error = np.linalg.norm(scale * vio[:, :3, 3] @ rot_z(yaw).T + shift - truth[frame, :3, 3], axis=1)
        angle = rotation_angle_deg(rot_z(yaw) @ vio[:, :3, :3], truth[frame, :3, :3])
        print(
            f"  yaw + translation{' + scale' if with_scale else ''}: scale {scale:.4f}, centre error median "
            f"{100 * np.median(error):.2f} cm, max {100 * error.max():.2f} cm; rotation median {np.median(angle):.2f} "
            f"deg, max {angle.max():.2f} deg"
        )


def refined_camera_errors(run: Path, view: str) -> dict:
    """refine_cameras' cameras (before the contact alignment) against the truth, as evaluate measures them."""
    sequence = run / "results/demo/seq0"
    sync, meta = read_json(sequence / "sync.json"), read_json(sequence / view / "view.json")
    cameras = read_npz(sequence / view / "cameras.npz", ("c2w",))["c2w"]
    truth = read_npz(run / f"groundtruth/demo/seq0/cameras_{view}.npz", ("c2w",))["c2w"]
    truth = truth @ sensor_to_upright(meta["rotate_upright_cw"])
    start = sync["start"][view]
    return camera_errors(cameras, truth[start : start + len(cameras)])


def demos(main: Path, sai: Path) -> None:
    runs = {"canonical phones": main, "SpectacularAI phones": sai}
    print(f"{'':44s}" + "".join(f"{name:>24s}" for name in runs))
    for view in VIEWS:
        errors = {name: refined_camera_errors(path, view) for name, path in runs.items()}
        for key in errors["canonical phones"]:
            print(f"{view} refined cameras {key:28s}" + "".join(f"{errors[name][key]:24.4f}" for name in runs))
    evals = {name: path / "results/demo/seq0/eval.json" for name, path in runs.items()}
    if all(path.is_file() for path in evals.values()):
        evals = {name: read_json(path) for name, path in evals.items()}
        for key, value in evals["canonical phones"].items():
            if isinstance(value, (int, float)):
                print(f"eval.json {key:34s}" + "".join(f"{evals[name].get(key, float('nan')):24.4f}" for name in runs))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--demo-main", type=Path)
    parser.add_argument("--demo-sai", type=Path)
    args = parser.parse_args()
    if args.demo_main and args.demo_sai:
        demos(args.demo_main, args.demo_sai)
    else:
        walk(args.frames)
