"""Sync estimators with one view shifted by known offsets: error in frames.

- The demo (the outputs of a finished run in this checkout: frames, keypoints.npz and
  registration.npz of both views, each per raw frame): the first frames of one view are
  cut away, which moves its sync instant by that many frames; the laser-dot proposal
  (both start indices) and the keypoints' offset are compared with the truth.
- pose2sim-s00-t02 (real BODY_25B detections of two people by four calibrated still
  cameras, 60 fps, 100 frames): for each of the 6 camera pairs, the second camera's
  detections shifted by known offsets (frames cut from one camera's start); the keypoints'
  offset and Pose2Sim's keypoint-speed correlation against the known shift.

    python bench/sync.py [--demo-only | --pose2sim-only] [--pose2sim PATH]
"""

from __future__ import annotations

import argparse
import json
import time
import tomllib
from itertools import combinations
from pathlib import Path

import cv2
import numpy as np

from _common import ROOT, SHARED_DATA, checkout_config, print_table
from capture4d.io import read_image
from capture4d.keypoints.imported import read_openpose
from capture4d.settings import SyncViews, from_config
from capture4d.views import VIEWS
from capture4d.views.sync import keypoint_offset, propose_start, speed_offset, spot_candidates

DEMO_SHIFTS = (-30, -7, 0, 12, 20)  # > 0: frames cut from v2's start, < 0: from v1's (the cue must stay in view)
POSE2SIM_SHIFTS = (-30, -7, 0, 12, 45)


def _cut(shift: int) -> dict[str, int]:
    return {"v1": max(-shift, 0), "v2": max(shift, 0)}


def demo(sequence: Path, truth: Path, config: SyncViews) -> None:
    truth_sync = json.loads((truth / "sync.json").read_text())
    views = {}
    started = time.perf_counter()
    for view in VIEWS:
        frames = json.loads((sequence / view / "view.json").read_text())["frames"]
        candidates, brightness = [], []
        for f in range(frames):
            image = read_image(sequence / view / "frames" / f"{f:06d}.jpg")
            candidates.append(spot_candidates(image))
            brightness.append(image.mean())
        registration = np.load(sequence / view / "registration.npz")
        views[view] = {
            "candidates": np.stack(candidates),
            "brightness": np.array(brightness),
            "keypoints": np.load(sequence / view / "keypoints.npz")["keypoints"],
            "c2w": registration["c2w"],
            "K": registration["K"],
        }
    cue_s = (time.perf_counter() - started) / sum(len(v["candidates"]) for v in views.values())
    rows = []
    for shift in DEMO_SHIFTS:
        cut = _cut(shift)
        true = {v: truth_sync[f"{v}_start"] - cut[v] for v in VIEWS}
        cue = {
            v: propose_start(views[v]["candidates"][cut[v] :], views[v]["brightness"][cut[v] :], config.window)[0]
            for v in VIEWS
        }
        started = time.perf_counter()
        kp = keypoint_offset(
            views["v1"]["keypoints"][cut["v1"] :],
            views["v2"]["keypoints"][cut["v2"] :],
            views["v1"]["K"],
            views["v1"]["c2w"][cut["v1"] :],
            views["v2"]["K"],
            views["v2"]["c2w"][cut["v2"] :],
            config.min_overlap,
            config.truncate_px,
        )
        kp_s = time.perf_counter() - started
        speed = speed_offset(
            views["v1"]["keypoints"][cut["v1"] :], views["v2"]["keypoints"][cut["v2"] :], config.min_overlap
        )
        true_offset = true["v2"] - true["v1"]
        rows.append(
            (
                shift,
                f"{true['v1']}/{true['v2']}",
                f"{cue['v1']['start']}/{cue['v2']['start']}",
                max(abs(cue[v]["start"] - true[v]) for v in VIEWS),
                round(min(cue[v]["confidence"] for v in VIEWS), 2),
                true_offset,
                round(kp["offset"], 2),
                round(abs(kp["offset"] - true_offset), 2),
                round(kp["confidence"], 2),
                speed["offset"],
                abs(speed["offset"] - true_offset),
                round(kp_s, 2),
            )
        )
    print_table(
        f"Demo ({sequence}): one view's first frames cut; cue {1000 * cue_s:.0f} ms per frame",
        (
            "shift",
            "true v1/v2",
            "cue v1/v2",
            "cue_err_frames",
            "cue_conf",
            "true_offset",
            "keypoints",
            "kp_err_frames",
            "kp_conf",
            "speed_corr",
            "speed_err_frames",
            "kp_s",
        ),
        rows,
    )


def _pose2sim_cameras(folder: Path) -> dict[str, dict]:
    calibration = tomllib.loads((folder / "calibration.toml").read_text())
    cameras = {}
    for name, cam in calibration.items():
        if not isinstance(cam, dict) or "matrix" not in cam:
            continue
        w2c = np.eye(4)
        w2c[:3, :3] = cv2.Rodrigues(np.array(cam["rotation"], float))[0]
        w2c[:3, 3] = cam["translation"]
        cameras[name.replace("_", "")] = {
            "K": np.array(cam["matrix"]),
            "dist": np.array(cam["distortions"]),
            "c2w": np.linalg.inv(w2c),
        }
    return cameras


def _pose2sim_keypoints(folder: Path, camera: str, K: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """(T, 2 x 23, 3): both people's keypoints per frame (people[0] is P1, people[1] P2) as the
    import backend reads them (``read_openpose``: BODY_25B to the KEYPOINTS layout), undistorted; a
    missing person or point has confidence 0."""
    files = sorted((folder / "keypoints" / f"{camera}_json").glob("*.json"))
    out = np.concatenate([read_openpose(files, camera, layout="body_25b", person=p) for p in (0, 1)], axis=1)
    seen = out[..., 2] > 0
    undistorted = cv2.undistortPoints(out[seen][:, None, :2], K, dist, P=K)[:, 0]
    out[seen, :2] = undistorted
    return out


def pose2sim(folder: Path, config: SyncViews) -> None:
    """Each pair's offset unshifted (its recording's own, which need not be 0: the loop
    cam01 -> cam02 -> cam03 checks it), then the error of recovering each known shift."""
    cameras = _pose2sim_cameras(folder)
    keypoints = {name: _pose2sim_keypoints(folder, name, cam["K"], cam["dist"]) for name, cam in cameras.items()}

    def estimate(a, b, shift):
        cut = {a: max(-shift, 0), b: max(shift, 0)}  # b's start - a's moves by -shift
        kp = {c: keypoints[c][cut[c] :] for c in (a, b)}
        c2w = {c: np.tile(cameras[c]["c2w"], (len(kp[c]), 1, 1)) for c in (a, b)}
        started = time.perf_counter()
        result = keypoint_offset(
            kp[a], kp[b], cameras[a]["K"], c2w[a], cameras[b]["K"], c2w[b], config.min_overlap, config.truncate_px
        )
        return result, speed_offset(kp[a], kp[b], config.min_overlap), time.perf_counter() - started

    pairs = list(combinations(sorted(cameras), 2))
    native = {pair: estimate(*pair, 0) for pair in pairs}
    print_table(
        "pose2sim-s00-t02 as recorded: each pair's own offset (frames at 60 fps)",
        ("pair", "keypoints", "kp_conf", "kp_cost_px", "speed_corr"),
        [
            (f"{a}-{b}", round(k["offset"], 2), round(k["confidence"], 2), round(k["cost_px"], 2), sp["offset"])
            for (a, b), (k, sp, _) in native.items()
        ],
    )
    o = {pair: native[pair][0]["offset"] for pair in pairs}
    print(
        "loop closure (frames): cam01-cam02 + cam02-cam03 - cam01-cam03 = "
        f"{o[('cam01', 'cam02')] + o[('cam02', 'cam03')] - o[('cam01', 'cam03')]:+.2f}; "
        f"cam01-cam03 + cam03-cam04 - cam01-cam04 = "
        f"{o[('cam01', 'cam03')] + o[('cam03', 'cam04')] - o[('cam01', 'cam04')]:+.2f}"
    )
    rows, kp_errors, kp_raw_errors, speed_errors = [], [], [], []
    for a, b in pairs:
        for shift in POSE2SIM_SHIFTS:
            result, speed, seconds = estimate(a, b, shift)
            kp_errors.append(abs(result["offset"] - o[(a, b)] + shift))
            kp_raw_errors.append(abs(result["offset"] + shift))
            speed_errors.append(abs(speed["offset"] + shift))
            rows.append(
                (
                    f"{a}-{b}",
                    shift,
                    round(result["offset"], 2),
                    round(kp_errors[-1], 2),
                    round(kp_raw_errors[-1], 2),
                    round(result["confidence"], 2),
                    speed["offset"],
                    speed_errors[-1],
                    round(seconds, 3),
                )
            )
    print_table(
        "pose2sim-s00-t02: the second camera of each pair shifted by known offsets (real BODY_25B detections)",
        (
            "pair",
            "shift",
            "keypoints",
            "kp_err_frames",
            "kp_err_vs_0_frames",
            "kp_conf",
            "speed_corr",
            "speed_err_frames",
            "kp_s",
        ),
        rows,
    )
    for name, errors in (
        ("keypoints (shift recovered)", kp_errors),
        ("keypoints (against an offset of 0)", kp_raw_errors),
        ("speed correlation (against an offset of 0)", speed_errors),
    ):
        errors = np.array(errors)
        print(
            f"{name}: max error {errors.max():.2f} frames, median {np.median(errors):.2f}, "
            f"within 1 frame {np.mean(errors <= 1):.0%} of {len(errors)}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demo-only", action="store_true")
    parser.add_argument("--pose2sim-only", action="store_true")
    parser.add_argument(
        "--pose2sim",
        type=Path,
        default=SHARED_DATA / "pose2sim-s00-t02",
        help="the pose2sim-s00-t02 folder (default: shared/data beside the checkout)",
    )
    args = parser.parse_args()
    config = from_config(SyncViews, checkout_config())
    if not args.demo_only:
        pose2sim(args.pose2sim, config)
    if not args.pose2sim_only:
        demo(ROOT / "results/demo/seq0", ROOT / "groundtruth/demo/seq0", config)


if __name__ == "__main__":
    main()
