"""Camera accuracy under phone odometry drift: a sweep of the heading drift rate.

  ./run python bench/drift.py [--levels 0 0.25 0.5 1] [--results DIR] [--truth DIR] [--seed 0]

It measures this checkout's register_views trajectory fit and refine_cameras refinement, with
this checkout's settings (config.yaml over the schema's defaults); to compare two versions,
run it in both checkouts (each on its own demo run).

Reuses the demo's registrations (each registered frame's inlier 2D-3D matches in
``registration.npz``; its pose is re-estimated from them by pycolmap) and its 2D keypoints,
and regenerates only the phone trajectories: the demo's drift model (``vio_drift``) at each
heading level, tilt 0.12 times the heading (0.03 deg/m at 0.25), 1 % translation. For each
level, camera centre and rotation errors (median, p90 over the synchronised frames, both
views) against the demo's true cameras, after the trajectory fit alone (register_views) and
after the joint refinement (refine_cameras), and the seconds each took (one thread).
"""

from __future__ import annotations

import os

# One thread, as the timings always were. Set before numpy loads: capture4d.logs.limit_threads
# comes too late here, since importing capture4d.logs loads numpy (through capture4d.io).
os.environ.update({name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")})

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from _common import ROOT, checkout_config  # noqa: E402
from capture4d.geometry import rotation_angle_deg  # noqa: E402
from capture4d.settings import RefineCameras, RegisterViews, from_config  # noqa: E402
from capture4d.views.drift import align_trajectory  # noqa: E402
from capture4d.views.refine import HumanTerm, ViewFit, refine_trajectories  # noqa: E402

SEQ = Path("demo/seq0")
VIEWS = ("v1", "v2")


def _inputs(results: Path, truth: Path, levels: list[float], seed: int) -> dict:
    """Everything the sweep needs, as arrays: per level and view, the drifted phone
    trajectory and registered poses on the synchronised frames; the keypoints; the truth."""
    import pycolmap

    from capture4d.demo.sequence import DriftModel, vio_drift
    from capture4d.geometry import pixel_corner_intrinsics
    from capture4d.views.frames import sensor_to_upright

    sync = json.loads((results / SEQ / "sync.json").read_text())
    count = sync["frames"]
    out = {"fps": sync["fps"], "levels": np.array(levels)}
    for k, view in enumerate(VIEWS):
        meta = json.loads((results / SEQ / view / "view.json").read_text())
        reg = np.load(results / SEQ / view / "registration.npz")
        truth_npz = np.load(truth / SEQ / f"cameras_{view}.npz")
        to_upright = sensor_to_upright(meta["rotate_upright_cw"])
        start = sync["start"][view]
        # The registration covers the synchronised frames or the whole recording.
        first = 0 if len(reg["phone_c2w"]) == len(truth_npz["c2w"]) else start
        K = pixel_corner_intrinsics(reg["K"])
        camera = pycolmap.Camera(
            model="PINHOLE", width=meta["width"], height=meta["height"], params=[K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
        )
        options = pycolmap.AbsolutePoseEstimationOptions()
        options.ransac.max_error = 6.0
        options.ransac.random_seed = 0
        frames, poses, point_frame = [], [], []
        for f in reg["registered_frames"]:
            row = int(f) + first - start
            if not 0 <= row < count:
                continue
            pick = reg["point_frame"] == f
            pose = pycolmap.estimate_and_refine_absolute_pose(
                reg["points2D"][pick], reg["points3D"][pick], camera, options
            )
            frames.append(row)
            poses.append(np.linalg.inv(np.vstack([pose["cam_from_world"].matrix(), [0, 0, 0, 1]])))
            point_frame.append(np.flatnonzero(pick))
        raw_truth = truth_npz["c2w"] @ to_upright
        truth_c2w = raw_truth[start : start + count]
        if np.linalg.norm(poses[0][:3, 3] - truth_c2w[frames[0], :3, 3]) > 0.05:
            raise SystemExit(
                f"{view}: registered frame {frames[0]} is not where the truth is; "
                "are the results and the ground truth from the same demo run?"
            )
        points = np.concatenate(point_frame)
        rows = np.concatenate([np.full(len(p), r) for p, r in zip(point_frame, frames)])
        out.update(
            {
                f"{view}_frames": np.array(frames),
                f"{view}_registered": np.array(poses),
                f"{view}_K": K,
                f"{view}_point_row": rows,
                f"{view}_points2D": reg["points2D"][points],
                f"{view}_points3D": reg["points3D"][points],
                f"{view}_truth": truth_c2w,
                f"{view}_keypoints": np.load(results / SEQ / view / "keypoints.npz")["keypoints"][:count],
            }
        )
        for level in levels:
            model = DriftModel(heading_deg_per_m=level, tilt_deg_per_m=0.12 * level)
            error = vio_drift(truth_npz["c2w"], model, np.random.default_rng([seed, k]), heading0=0.3 + k)
            phone = truth_npz["phone_from_scene"] @ error @ raw_truth
            out[f"{view}_phone_{level}"] = phone[start : start + count]
    return out


def _errors(cams: np.ndarray, truth: np.ndarray) -> list[float]:
    centre = np.linalg.norm(cams[:, :3, 3] - truth[:, :3, 3], axis=1) * 1000
    rotation = rotation_angle_deg(cams[:, :3, :3], truth[:, :3, :3])
    return [
        float(np.median(centre)),
        float(np.percentile(centre, 90)),
        float(np.median(rotation)),
        float(np.percentile(rotation, 90)),
    ]


def sweep(data: dict, register: RegisterViews, refine: RefineCameras) -> dict:
    """The trajectory fit and the refinement at every level of ``data`` (``_inputs``)."""
    fps = float(data["fps"])
    keypoints = np.stack([data[f"{view}_keypoints"] for view in VIEWS])
    result = {}
    for level in data["levels"]:
        fits, rows, started = [], [], time.perf_counter()
        for view in VIEWS:
            frames, phone = data[f"{view}_frames"], data[f"{view}_phone_{level}"]
            registered = {int(f): pose for f, pose in zip(frames, data[f"{view}_registered"])}
            c2w, _, parameters = align_trajectory(
                phone,
                registered,
                fps,
                register.ransac_threshold_m,
                register.with_scale,
                register.drift_knot_spacing_s,
                register.drift_smoothness,
                np.random.default_rng(0),
                register.outlier_m,
                register.outlier_deg,
            )
            details = {
                int(f): {
                    "points2D": data[f"{view}_points2D"][data[f"{view}_point_row"] == f],
                    "points3D": data[f"{view}_points3D"][data[f"{view}_point_row"] == f],
                }
                for f in frames
            }
            fits.append(ViewFit(phone, details, data[f"{view}_K"], parameters))
            rows.append(_errors(c2w, data[f"{view}_truth"]))
        fitted = time.perf_counter() - started
        human = HumanTerm(keypoints, refine.human_weight, refine.min_conf)
        cams, _ = refine_trajectories(fits, fps, refine.drift_smoothness, human)
        refined = [_errors(c, data[f"{view}_truth"]) for c, view in zip(cams, VIEWS)]
        result[float(level)] = {
            "fit": rows,
            "refined": refined,
            "fit_s": fitted,
            "refine_s": time.perf_counter() - started - fitted,
        }
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--levels", type=float, nargs="+", default=[0.0, 0.25, 0.5, 1.0], help="heading deg/m")
    parser.add_argument("--results", type=Path, default=ROOT / "results", help="the demo run's results/")
    parser.add_argument("--truth", type=Path, default=ROOT / "groundtruth", help="the demo run's groundtruth/")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    config = checkout_config()
    data = _inputs(args.results, args.truth, args.levels, args.seed)
    frames = [len(data[f"{v}_frames"]) for v in VIEWS]
    print(f"{ROOT}: registered frames per view {frames} from {args.results}")
    results = sweep(data, from_config(RegisterViews, config), from_config(RefineCameras, config))
    print(
        "\nCamera errors against the demo's truth, synchronised frames; per view v1 | v2: "
        "centre mm median/p90, rotation deg median/p90"
    )
    print(
        f"{'heading deg/m':>13}  {'stage':8}  {'v1 centre':>11}  {'v1 rot':>11}  "
        f"{'v2 centre':>11}  {'v2 rot':>11}  {'s':>5}"
    )
    for level in args.levels:
        entry = results[float(level)]
        for stage, seconds in (("fit", entry["fit_s"]), ("refined", entry["refine_s"])):
            cells = "  ".join(f"{e[0]:5.1f}/{e[1]:5.1f}  {e[2]:5.2f}/{e[3]:5.2f}" for e in entry[stage])
            print(f"{level:13.2f}  {stage:8}  {cells}  {seconds:5.1f}")


if __name__ == "__main__":
    main()
