"""The ``import`` backend: keypoints a detector produced elsewhere, in a view's recording folder.

- OpenPose-style JSON, one file per frame (``people`` with ``pose_keypoints_2d``), in the
  first of ``pose-associated/``, ``pose/`` (Pose2Sim's folders) or ``keypoints/`` that
  exists; the files may sit in one ``camNN_json/`` folder inside it (Pose2Sim). Each file's
  frame is the last number in its name (``cam01.0012.json``, ``take_000000000012_keypoints.json``),
  counted from 0 as OpenPose and Pose2Sim write them; a frame without a file is a missing frame.
- COCO: one ``keypoints.json`` (``images`` with ``file_name``, in frame order when sorted, and
  ``annotations`` with ``keypoints`` per person), COCO-17 with COCO-WholeBody's ``foot_kpts``
  when given, or COCO-WholeBody's 23 or 133 keypoints in one list.

Layouts (``keypoints.import_layout``; ``auto`` picks by the number of points where that is
unambiguous): OpenPose BODY_25 and BODY_25B (25 points each: must be named), COCO-18,
COCO-17 (RTMPose/MMPose exporters), HALPE-26, COCO-WholeBody (23 or 133). Keypoints a layout
does not have (COCO-18's and COCO-17's feet) are written as missing. A declared 25-point layout
is checked against the points (BODY_25's eyes are 15 and 16, BODY_25B's 1 and 2: only the right
ones lie beside the nose): a file that reads as the other is refused, not misread.

Coordinates are used as written: OpenPose, MMPose and COCO put a pixel's centre at integer
coordinates, as OpenCV and this project do.

An empty person (``{}``, no points, or all points zero) is no person; a frame without
anybody is a missing frame. Several people: ``keypoints.import_person`` picks ``people[i]``
in every frame (Pose2Sim's ``pose-associated`` keeps each person's index), or ``auto``
follows everybody through the frames by 2D continuity and keeps the track seen the most
(summed confidence).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
from ..body.skeleton import KEYPOINTS
from ..io import InputError

_MISSING = (None,) * 6
# For each layout: its number of points, and the index in it of each KEYPOINTS entry (None: absent).
LAYOUTS = {
    "body_25": (25, (0, 16, 15, 18, 17, 5, 2, 6, 3, 7, 4, 12, 9, 13, 10, 14, 11, 19, 20, 21, 22, 23, 24)),
    "body_25b": (25, tuple(range(17)) + (19, 20, 21, 22, 23, 24)),
    "coco_18": (18, (0, 15, 14, 17, 16, 5, 2, 6, 3, 7, 4, 11, 8, 12, 9, 13, 10) + _MISSING),
    "coco_17": (17, tuple(range(17)) + _MISSING),
    "halpe_26": (26, tuple(range(17)) + (20, 22, 24, 21, 23, 25)),
    "wholebody_23": (23, tuple(range(23))),
    "wholebody_133": (133, tuple(range(23))),
}
# The eyes in each 25-point layout: beside the nose in the right one; in the other, BODY_25's
# eyes are BODY_25B's ankles and BODY_25B's eyes BODY_25's neck and right shoulder.
_EYES = {"body_25": (15, 16), "body_25b": (1, 2)}
FOLDERS = ("pose-associated", "pose", "keypoints")


def _known() -> str:
    return ", ".join(f"{name} ({count})" for name, (count, _) in LAYOUTS.items())


def _layout_for(count: int, layout: str, where: str) -> str:
    if layout != "auto":
        if LAYOUTS[layout][0] != count:
            raise InputError(
                f"{where}: {count} keypoints per person, but keypoints.import_layout is {layout!r} "
                f"({LAYOUTS[layout][0]}); known layouts: {_known()}"
            )
        return layout
    matches = [name for name, (n, _) in LAYOUTS.items() if n == count]
    if len(matches) == 1:
        return matches[0]
    if not matches:
        raise InputError(f"{where}: {count} keypoints per person; known layouts: {_known()}")
    raise InputError(
        f"{where}: {count} keypoints per person could be {' or '.join(matches)}: set "
        f"keypoints.import_layout to the detector's layout (known layouts: {_known()})"
    )


def _eye_spread(points: np.ndarray, layout: str) -> float:
    """Median distance of a layout's eyes from the nose, in units of the person's size."""
    seen = points[..., 2] > 0
    size = np.array([np.ptp(p[s, :2], axis=0).max() if s.sum() > 1 else 0.0 for p, s in zip(points, seen)])
    eyes = list(_EYES[layout])
    both = seen[:, 0] & seen[:, eyes].all(1) & (size > 0)
    if not both.any():
        return np.nan
    gap = np.linalg.norm(points[both][:, eyes, :2] - points[both][:, None, 0, :2], axis=-1).max(1)
    return float(np.median(gap / size[both]))


def _check_25(points: np.ndarray, layout: str, where: str) -> None:
    """Refuse BODY_25B read as BODY_25 and the other way round, where the points tell them apart."""
    other = "body_25b" if layout == "body_25" else "body_25"
    mine, theirs = _eye_spread(points, layout), _eye_spread(points, other)
    if mine > 0.1 and theirs < mine / 3:
        raise InputError(
            f"{where}: keypoints.import_layout is {layout!r}, but the points read as {other!r} "
            f"(the eyes {mine:.2f} of the person's size from the nose as {layout}, "
            f"{theirs:.2f} as {other})"
        )


def _convert(people: list[np.ndarray], layout: str, where: str) -> list[np.ndarray]:
    count, index = LAYOUTS[layout]
    if layout in _EYES and people:
        _check_25(np.stack(people), layout, where)
    out = []
    for person in people:
        values = np.zeros((len(KEYPOINTS), 3))
        present = [(k, i) for k, i in enumerate(index) if i is not None]
        values[[k for k, _ in present]] = person[[i for _, i in present]]
        out.append(values)
    return out


def _frame_number(path: Path) -> int:
    numbers = re.findall(r"\d+", path.name.removesuffix(".json").removesuffix("_keypoints"))
    if not numbers:
        raise InputError(f"{path}: no frame number in the file name")
    return int(numbers[-1])


def keypoint_files(view_dir: Path, where: str) -> list[Path]:
    """The files the import backend reads for a view (OpenPose-style JSON per frame, or one COCO file)."""
    for name in FOLDERS:
        folder = view_dir / name
        if not folder.is_dir():
            continue
        cameras = sorted(p for p in folder.iterdir() if p.is_dir() and p.name.endswith("_json"))
        if len(cameras) > 1:
            raise InputError(
                f"{folder} ({where}): {len(cameras)} camera folders "
                f"({', '.join(p.name for p in cameras)}); keep this view's one"
            )
        files = sorted((cameras[0] if cameras else folder).glob("*.json"))
        if not files:
            raise InputError(f"{folder} ({where}): no OpenPose-style *.json keypoint files")
        return files
    if (view_dir / "keypoints.json").is_file():
        return [view_dir / "keypoints.json"]
    raise InputError(
        f"{view_dir} ({where}): keypoints.backend is 'import' but there is no {'/, '.join(FOLDERS)}/ "
        "folder (OpenPose-style JSON) nor keypoints.json (COCO)"
    )


def read_openpose(files: list[Path], where: str, layout: str = "auto", person: str | int = "auto") -> np.ndarray:
    """(N, 23, 3) keypoints, frame n from the file numbered n (missing frames empty)."""
    numbers = [_frame_number(path) for path in files]
    if len(set(numbers)) < len(numbers):
        duplicate = next(n for n in numbers if numbers.count(n) > 1)
        raise InputError(f"{files[0].parent} ({where}): two files for frame {duplicate}")
    frames: list[list[np.ndarray | None]] = [[] for _ in range(max(numbers) + 1)]
    counts = set()
    for number, path in zip(numbers, files):
        try:
            people = json.loads(path.read_text())["people"]
            found = [
                np.asarray(p.get("pose_keypoints_2d") or [], float).reshape(-1, 3) if p else np.zeros((0, 3))
                for p in people
            ]
        except (json.JSONDecodeError, KeyError, TypeError, AttributeError, ValueError) as err:
            raise InputError(f"{path} ({where}, field 'people'): not an OpenPose keypoint file ({err})") from None
        # An empty entry keeps its place: people[i] is person i in Pose2Sim's associated files.
        frames[number] = [p if len(p) and p[:, 2].any() else None for p in found]
        counts |= {len(p) for p in found if len(p)}
    if len(counts) > 1:
        raise InputError(
            f"{files[0].parent} ({where}, field 'pose_keypoints_2d'): people with {sorted(counts)} "
            "keypoints in one view"
        )
    if not counts:
        return np.zeros((len(frames), len(KEYPOINTS), 3))
    layout = _layout_for(counts.pop(), layout, f"{files[0].parent} ({where}, field 'pose_keypoints_2d')")
    everybody = [p for people in frames for p in people if p is not None]
    converted = iter(_convert(everybody, layout, f"{files[0].parent} ({where})"))
    frames = [[next(converted) if p is not None else None for p in people] for people in frames]
    return _choose(frames, person)


def read_coco(path: Path, where: str, layout: str = "auto", person: str | int = "auto") -> np.ndarray:
    try:
        data = json.loads(path.read_text())
        images = sorted(data["images"], key=lambda image: image["file_name"])
        annotations = data["annotations"]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise InputError(f"{path} ({where}): not a COCO keypoint file ({err})") from None
    by_image: dict[int, list[np.ndarray]] = {}
    for i, annotation in enumerate(annotations):
        values = np.asarray(annotation.get("keypoints", []), float).reshape(-1, 3)
        field = f"{path} ({where}, field 'annotations[{i}].keypoints')"
        if len(values) == 17 and annotation.get("foot_kpts"):
            feet = np.asarray(annotation["foot_kpts"], float).reshape(-1, 3)
            if len(feet) != 6:
                raise InputError(
                    f"{path} ({where}, field 'annotations[{i}].foot_kpts'): {len(feet)} keypoints; expected 6"
                )
            values = np.concatenate([values, feet])
        (values,) = _convert([values], _layout_for(len(values), layout, field), field)
        values[:, 2] = np.where(values[:, 2] > 0, annotation.get("score", 1.0), 0.0)  # COCO flags -> confidence
        by_image.setdefault(annotation["image_id"], []).append(values)
    frames: list[list[np.ndarray | None]] = [list(by_image.get(image["id"], [])) for image in images]
    return _choose(frames, person)


def _choose(frames: list[list[np.ndarray | None]], person: str | int) -> np.ndarray:
    """One person per frame: ``people[person]``, or the longest 2D track (``auto``)."""
    if isinstance(person, int):
        chosen = [people[person] if person < len(people) else None for people in frames]
    else:
        chosen = _longest_track(frames)
    return np.stack([p if p is not None else np.zeros((len(KEYPOINTS), 3)) for p in chosen])


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    """Mean pixel distance over the keypoints both poses have, in units of ``a``'s size."""
    both = (a[:, 2] > 0) & (b[:, 2] > 0)
    if not both.any():
        return np.inf
    seen = a[a[:, 2] > 0, :2]
    size = max(np.linalg.norm(seen.max(0) - seen.min(0)), 1.0)
    return float(np.linalg.norm(a[both, :2] - b[both, :2], axis=-1).mean() / size)


def _longest_track(frames: list[list[np.ndarray | None]], max_jump: float = 0.5) -> list[np.ndarray | None]:
    """Link every frame's people to the tracks of the previous ones (nearest pose, at most ``max_jump``
    of a person's size away), and return the track with the most summed confidence."""
    from scipy.optimize import linear_sum_assignment  # here: the workflow's input functions import this module

    tracks: list[dict] = []  # each: last pose, and the pose per frame
    for t, people in enumerate(frames):
        people = [p for p in people if p is not None]
        if not people:
            continue
        cost = np.array([[_distance(track["last"], p) for p in people] for track in tracks]).reshape(-1, len(people))
        rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, 1e9))
        taken = set()
        for r, c in zip(rows, cols):
            if cost[r, c] <= max_jump:
                tracks[r]["last"] = people[c]
                tracks[r]["poses"][t] = people[c]
                taken.add(c)
        tracks += [{"last": p, "poses": {t: p}} for c, p in enumerate(people) if c not in taken]
    if not tracks:
        return [None] * len(frames)
    best = max(tracks, key=lambda track: sum(p[:, 2].sum() for p in track["poses"].values()))
    return [best["poses"].get(t) for t in range(len(frames))]


def read_imported(
    view_dir: Path, scene: str, sequence: str, layout: str = "auto", person: str | int = "auto"
) -> np.ndarray:
    """(N, 23, 3) keypoints (KEYPOINTS layout) for every recorded frame of a view."""
    where = f"scene {scene!r}, sequence {sequence!r}"
    files = keypoint_files(view_dir, where)
    if files[0].name == "keypoints.json" and files[0].parent == view_dir:
        return read_coco(files[0], where, layout, person)
    return read_openpose(files, where, layout, person)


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
