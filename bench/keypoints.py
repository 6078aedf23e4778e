"""2D detector benchmark: MediaPipe BlazePose on COCO people photos (PCK@0.05), and on the
demo's rendered frames against the true keypoints.

  ./run python bench/keypoints.py [--data ../shared/data] [--demo .] [--every 1]

On the demo (``--demo``: a checkout whose ``results/demo/seq0/v*/frames`` and
``groundtruth/demo/seq0`` exist, i.e. after ``demo_capture`` and ``view_frames``), BlazePose
runs in video mode over each view's whole recording (or every ``--every``-th frame) and
its keypoints are compared with the true ones projected by the true cameras: detection
rate, median and p90 pixel error, per joint group, and the time per frame.

BlazePose finds one person per image, so each annotated person is cropped from its
box (enlarged by 25%) and detected alone; PCK@alpha counts a visible annotated
keypoint as correct when the detection lies within alpha times the box's longer side.
Also prints the detector's time per crop.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from _common import ROOT, SHARED_DATA, print_table
from capture4d.human.evaluate import KEYPOINT_GROUPS, detector_errors, project_truth
from capture4d.contracts import Body
from capture4d.io import read_image, read_json, read_npz
from capture4d.keypoints.mediapipe_pose import detect, pck
from capture4d.views import VIEWS
from capture4d.views.frames import sensor_to_upright


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=SHARED_DATA)
    parser.add_argument("--min-keypoints", type=int, default=5, help="skip people with fewer annotated keypoints")
    parser.add_argument("--demo", type=Path, default=ROOT, help="checkout with the demo's frames and ground truth")
    parser.add_argument("--every", type=int, default=1, help="demo: detect on every N-th recorded frame")
    parser.add_argument("--skip-coco", action="store_true")
    args = parser.parse_args()
    if not args.skip_coco:
        coco_people(args)
    demo_frames(args.demo, args.every)


def demo_frames(root: Path, every: int) -> None:
    results, truth_dir = root / "results/demo/seq0", root / "groundtruth/demo/seq0"
    if not (results / "v1/frames").is_dir() or not (truth_dir / "body.npz").is_file():
        print(f"\n{results}/v*/frames or {truth_dir} missing: run the demo up to view_frames first")
        return
    truth = Body.load(truth_dir / "body.npz").keypoints
    truth_sync = read_json(truth_dir / "sync.json")
    rows, group_rows = [], []
    for view in VIEWS:
        meta = read_json(results / view / "view.json")
        frame_ids = np.arange(0, meta["frames"], every)
        start = time.perf_counter()
        detected, _, _ = detect(read_image(results / view / "frames" / f"{f:06d}.jpg") for f in frame_ids)
        per_frame = (time.perf_counter() - start) / len(frame_ids)
        c2w = read_npz(truth_dir / f"cameras_{view}.npz", ("c2w",))["c2w"] @ sensor_to_upright(
            meta["rotate_upright_cw"]
        )
        pixels, inside = project_truth(
            truth, c2w, np.asarray(meta["K"]), (meta["width"], meta["height"]), frame_ids, truth_sync[f"{view}_start"]
        )
        e = detector_errors(detected, pixels, inside)
        rows.append(
            (view, e["frames"], e["detection_rate"], e["keypoints_found"], e["median_px"], e["p90_px"], per_frame)
        )
        group_rows.append(
            (view, *(f"{e['groups'][g]['median_px']:.1f} / {e['groups'][g]['p90_px']:.1f}" for g in KEYPOINT_GROUPS))
        )
    print_table(
        f"BlazePose on the demo's frames ({root}), against the true keypoints",
        ("view", "frames", "detection_rate", "keypoints_found", "median_px", "p90_px", "s_per_frame"),
        rows,
    )
    print_table("Per joint group: median / p90 px", ("view", *KEYPOINT_GROUPS), group_rows)


def coco_people(args) -> None:
    folder = args.data / "coco-people"
    coco = json.loads((folder / "test_coco.json").read_text())
    images = {image["id"]: image for image in coco["images"]}
    rows, hits, counts, found, seconds = [], {0.05: 0, 0.1: 0}, 0, 0, []
    for person in coco["annotations"]:
        if person["num_keypoints"] < args.min_keypoints:
            continue
        image = read_image(folder / images[person["image_id"]]["file_name"])
        x, y, w, h = person["bbox"]
        cx, cy, half = x + w / 2, y + h / 2, 0.625 * max(w, h)
        x0, y0 = int(max(cx - half, 0)), int(max(cy - half, 0))
        x1, y1 = int(min(cx + half, image.shape[1])), int(min(cy + half, image.shape[0]))
        start = time.perf_counter()
        keypoints, _, _ = detect([image[y0:y1, x0:x1]], video=False)
        seconds.append(time.perf_counter() - start)
        keypoints = keypoints[0, :17]  # the photos are annotated with COCO-17
        keypoints[:, 0] += x0
        keypoints[:, 1] += y0
        truth = np.array(person["keypoints"], float).reshape(17, 3)
        visible = truth[:, 2] > 0
        detected = keypoints[:, 2].any()
        found += detected
        row = [person["id"], int(visible.sum()), bool(detected)]
        for alpha in hits:
            value = pck(keypoints, truth, visible & detected, max(w, h), alpha) if detected else 0.0
            hits[alpha] += value * visible.sum()
            row.append(value)
        counts += visible.sum()
        rows.append(tuple(row))
    print_table(
        "BlazePose on coco-people, per annotated person",
        ("annotation", "visible", "found", "PCK@0.05", "PCK@0.1"),
        rows,
    )
    print_table(
        "Overall (a person the detector missed counts as all wrong)",
        ("people", "found", "keypoints", "PCK@0.05", "PCK@0.1", "s_per_crop"),
        [(len(rows), found, counts, hits[0.05] / counts, hits[0.1] / counts, float(np.mean(seconds)))],
    )


if __name__ == "__main__":
    main()
