"""2D detector benchmark: MediaPipe BlazePose on COCO people photos, PCK@0.05.

  ./run python bench/keypoints.py [--data ../shared/data]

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

from _common import SHARED_DATA, print_table
from capture4d.io import read_image
from capture4d.keypoints.mediapipe_pose import detect, pck


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=SHARED_DATA)
    parser.add_argument("--min-keypoints", type=int, default=5, help="skip people with fewer annotated keypoints")
    args = parser.parse_args()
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
    print_table("BlazePose on coco-people, per annotated person", ("annotation", "visible", "found", "PCK@0.05",
                                                                  "PCK@0.1"), rows)
    print_table("Overall (a person the detector missed counts as all wrong)",
                ("people", "found", "keypoints", "PCK@0.05", "PCK@0.1", "s_per_crop"),
                [(len(rows), found, counts, hits[0.05] / counts, hits[0.1] / counts, float(np.mean(seconds)))])


if __name__ == "__main__":
    main()
