"""Scene-scan frames from the canonical layout or nerfstudio's ``transforms.json``.

Both adapters produce the same list of :class:`ScanFrame`, which the later scene
stages read from the canonical index ``frames.json``. Intrinsics are OpenCV's: the first
pixel's centre at (0, 0); nerfstudio's ``cx``, ``cy`` (centre at (0.5, 0.5)) are moved by half a pixel.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry import OPENGL_TO_OPENCV
from ..io import InputError, check_rigid, read_json

CANONICAL = "cameras.json"
NERFSTUDIO = "transforms.json"


@dataclass
class ScanFrame:
    image: str  # path relative to the scan root
    depth: str | None
    K: np.ndarray  # (3, 3) for the image as stored
    width: int
    height: int
    c2w: np.ndarray  # (4, 4), OpenCV camera axes, scene world (Z up, metres)


@dataclass
class Scan:
    root: Path
    frames: list[ScanFrame]
    depth_scale: float  # metres per depth unit

    def to_json(self) -> dict:
        return {
            "root": str(self.root),
            "depth_scale": self.depth_scale,
            "frames": [
                {"image": f.image, "depth": f.depth, "K": f.K, "width": f.width, "height": f.height, "c2w": f.c2w}
                for f in self.frames
            ],
        }


def _matrix(value, shape, where: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where}: not a numeric matrix") from None
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise InputError(f"{where}: expected a finite {shape[0]}x{shape[1]} matrix, got shape {array.shape}")
    return array


def read_scan(scene_dir: str | Path, scene: str) -> Scan:
    """Read a scene scan folder, picking the adapter from the manifest it holds."""
    scene_dir = Path(scene_dir)
    if (scene_dir / CANONICAL).is_file():
        scan = _read_canonical(scene_dir / CANONICAL, scene)
    elif (scene_dir / NERFSTUDIO).is_file():
        scan = _read_nerfstudio(scene_dir / NERFSTUDIO, scene)
    else:
        raise InputError(f"{scene_dir} (scene {scene!r}): no {CANONICAL} or {NERFSTUDIO} in the scan folder")
    if not scan.frames:
        raise InputError(f"{scene_dir} (scene {scene!r}): the scan has no frames")
    for i, frame in enumerate(scan.frames):
        for key in ("image", "depth"):
            rel = getattr(frame, key)
            if rel is not None and not (scan.root / rel).is_file():
                raise InputError(f"{scan.root / rel} (scene {scene!r}, field frames[{i}].{key}): file not found")
    return scan


def _read_canonical(path: Path, scene: str) -> Scan:
    data = read_json(path)
    frames = []
    for i, entry in enumerate(data.get("frames", [])):
        where = f"{path} (scene {scene!r}, field frames[{i}]"
        try:
            c2w = _matrix(entry["c2w"], (4, 4), where + ".c2w)")
            K = _matrix(entry["K"], (3, 3), where + ".K)")
            frame = ScanFrame(entry["image"], entry.get("depth"), K, int(entry["width"]), int(entry["height"]), c2w)
        except KeyError as err:
            raise InputError(f"{where}): missing key {err}") from None
        check_rigid(c2w, where + ".c2w)")
        frames.append(frame)
    return Scan(path.parent, frames, float(data.get("depth_scale", 0.001)))


def _read_nerfstudio(path: Path, scene: str) -> Scan:
    data = read_json(path)
    frames = []
    for i, entry in enumerate(data.get("frames", [])):
        where = f"{path} (scene {scene!r}, field frames[{i}]"
        intr = {key: entry.get(key, data.get(key)) for key in ("fl_x", "fl_y", "cx", "cy", "w", "h")}
        missing = [key for key, value in intr.items() if value is None]
        if missing or "file_path" not in entry or "transform_matrix" not in entry:
            raise InputError(f"{where}): missing {missing or ['file_path/transform_matrix']}")
        # nerfstudio (like COLMAP) puts the first pixel's centre at (0.5, 0.5), OpenCV and this project at (0, 0).
        K = np.array([[intr["fl_x"], 0, intr["cx"] - 0.5], [0, intr["fl_y"], intr["cy"] - 0.5], [0, 0, 1]], float)
        c2w = _matrix(entry["transform_matrix"], (4, 4), where + ".transform_matrix)") @ OPENGL_TO_OPENCV
        check_rigid(c2w, where + ".transform_matrix)")
        frames.append(
            ScanFrame(entry["file_path"], entry.get("depth_file_path"), K, int(intr["w"]), int(intr["h"]), c2w)
        )
    return Scan(path.parent, frames, float(data.get("depth_unit_scale_factor", 0.001)))


def scan_from_json(data: dict) -> Scan:
    """Read back the canonical index written by :meth:`Scan.to_json`."""
    frames = [
        ScanFrame(f["image"], f["depth"], np.asarray(f["K"]), f["width"], f["height"], np.asarray(f["c2w"]))
        for f in data["frames"]
    ]
    return Scan(Path(data["root"]), frames, data["depth_scale"])
