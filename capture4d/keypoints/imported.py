"""The ``import`` backend: keypoints a detector produced elsewhere.

- OpenPose: a folder ``keypoints/`` with one ``*_keypoints.json`` per frame (in frame
  order), BODY_25 (with its feet) or COCO-18 (without) ``pose_keypoints_2d``.
- COCO: one ``keypoints.json`` in COCO's format (``images`` with ``file_name``, in frame
  order when sorted, and ``annotations`` with ``keypoints`` per person): COCO-17, with
  the feet as COCO-WholeBody's ``foot_kpts`` when given; or COCO-WholeBody's 23 or 133
  keypoints in one list (a whole-body detector's output), of which the first 23 are used.

Keypoints a layout does not have (COCO-18's and COCO-17's feet) are written as missing.

Several people in a frame: the most confident one in the first frame where anybody
is found, then whoever is nearest to the previous frame's person.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..body.skeleton import KEYPOINTS
from ..io import InputError

# Index in each layout of each keypoint (KEYPOINTS layout: COCO-17, then the feet).
OPENPOSE_BODY25_TO_KEYPOINTS = (0, 16, 15, 18, 17, 5, 2, 6, 3, 7, 4, 12, 9, 13, 10, 14, 11, 19, 20, 21, 22, 23, 24)
OPENPOSE_COCO18_TO_COCO = (0, 15, 14, 17, 16, 5, 2, 6, 3, 7, 4, 11, 8, 12, 9, 13, 10)


def _with_missing_feet(coco17: np.ndarray) -> np.ndarray:
    return np.concatenate([coco17, np.zeros((len(KEYPOINTS) - 17, 3))])


def _pick(people: list[np.ndarray], previous: np.ndarray | None) -> np.ndarray:
    if not people:
        return np.zeros((len(KEYPOINTS), 3))
    if previous is None or not previous[:, 2].any():
        return max(people, key=lambda p: p[:, 2].mean())
    centre = previous[previous[:, 2] > 0, :2].mean(0)

    def distance(p):
        seen = p[:, 2] > 0
        return np.linalg.norm(p[seen, :2].mean(0) - centre) if seen.any() else np.inf
    return min(people, key=distance)


def _track(frames: list[list[np.ndarray]]) -> np.ndarray:
    out, previous = [], None
    for people in frames:
        chosen = _pick(people, previous)
        out.append(chosen)
        if chosen[:, 2].any():
            previous = chosen
    return np.array(out).reshape(-1, len(KEYPOINTS), 3)


def read_openpose(folder: Path, where: str) -> np.ndarray:
    files = sorted(folder.glob("*.json"))
    if not files:
        raise InputError(f"{folder} ({where}): no OpenPose *_keypoints.json files")
    frames = []
    for path in files:
        try:
            people = json.loads(path.read_text())["people"]
        except (json.JSONDecodeError, KeyError) as err:
            raise InputError(f"{path} ({where}, field 'people'): not an OpenPose keypoint file ({err})") from None
        found = []
        for person in people:
            values = np.asarray(person.get("pose_keypoints_2d", []), float).reshape(-1, 3)
            if len(values) == 25:
                found.append(values[list(OPENPOSE_BODY25_TO_KEYPOINTS)])
            elif len(values) == 18:
                found.append(_with_missing_feet(values[list(OPENPOSE_COCO18_TO_COCO)]))
            else:
                raise InputError(f"{path} ({where}, field 'pose_keypoints_2d'): {len(values)} keypoints; "
                                 "expected BODY_25 (25) or COCO-18 (18)")
        frames.append(found)
    return _track(frames)


def read_coco(path: Path, where: str) -> np.ndarray:
    try:
        data = json.loads(path.read_text())
        images = sorted(data["images"], key=lambda image: image["file_name"])
        annotations = data["annotations"]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise InputError(f"{path} ({where}): not a COCO keypoint file ({err})") from None
    by_image: dict[int, list[np.ndarray]] = {}
    for i, annotation in enumerate(annotations):
        values = np.asarray(annotation.get("keypoints", []), float).reshape(-1, 3)
        if len(values) == 17:
            feet = np.asarray(annotation.get("foot_kpts", []), float).reshape(-1, 3)
            if len(feet) not in (0, 6):
                raise InputError(f"{path} ({where}, field 'annotations[{i}].foot_kpts'): "
                                 f"{len(feet)} keypoints; expected 6")
            values = np.concatenate([values, feet]) if len(feet) else _with_missing_feet(values)
        elif len(values) in (23, 133):
            values = values[:len(KEYPOINTS)]
        else:
            raise InputError(f"{path} ({where}, field 'annotations[{i}].keypoints'): {len(values)} keypoints; "
                             "expected COCO-17 (17) or COCO-WholeBody (23 or 133)")
        values[:, 2] = np.where(values[:, 2] > 0, annotation.get("score", 1.0), 0.0)  # COCO flags -> confidence
        by_image.setdefault(annotation["image_id"], []).append(values)
    return _track([by_image.get(image["id"], []) for image in images])


def read_imported(view_dir: Path, scene: str, sequence: str) -> np.ndarray:
    """(N, 23, 3) keypoints (KEYPOINTS layout) for every recorded frame of a view."""
    where = f"scene {scene!r}, sequence {sequence!r}"
    if (view_dir / "keypoints").is_dir():
        return read_openpose(view_dir / "keypoints", where)
    if (view_dir / "keypoints.json").is_file():
        return read_coco(view_dir / "keypoints.json", where)
    raise InputError(f"{view_dir} ({where}): keypoints.backend is 'import' but there is neither a keypoints/ "
                     "folder (OpenPose) nor keypoints.json (COCO)")


def boxes_from_keypoints(keypoints: np.ndarray, size: tuple[int, int], margin: float = 0.15) -> np.ndarray:
    """Person boxes (N, 4) around the detected keypoints; zeros where there are none."""
    boxes = np.zeros((len(keypoints), 4))
    width, height = size
    for t, kp in enumerate(keypoints):
        seen = kp[:, 2] > 0
        if not seen.any():
            continue
        lo, hi = kp[seen, :2].min(0), kp[seen, :2].max(0)
        pad = margin * (hi - lo) + 10
        boxes[t] = [*np.clip(lo - pad, 0, None), *np.minimum(hi + pad, [width - 1, height - 1])]
    return boxes
