"""A phone's recorded frames turned upright and scaled, with the intrinsics of the stored image.

Phones held upright record with a landscape sensor; the recorder writes sensor-oriented
frames and says by how much to turn them (``rotate_upright_cw`` in ``intrinsics.json``).
Turning a frame also turns the camera's axes, so the same rotation is applied to the
intrinsics and, through :func:`sensor_to_upright`, to every camera pose.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from ..io import InputError, read_image, read_json

VIDEO_NAMES = ("data.mov", "video.mp4", "video.mov", "data.mp4")
_CV2_ROTATION = {90: cv2.ROTATE_90_CLOCKWISE, 180: cv2.ROTATE_180, 270: cv2.ROTATE_90_COUNTERCLOCKWISE}
# Columns: the upright camera's x, y, z axes in sensor camera coordinates.
_UPRIGHT_AXES = {
    0: np.eye(3),
    90: np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
    180: np.diag([-1.0, -1.0, 1.0]),
    270: np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}


@dataclass
class ViewMeta:
    K: np.ndarray  # sensor intrinsics
    width: int
    height: int
    fps: float
    rotation: int  # degrees clockwise that make a frame upright


def read_meta(view_dir: Path, scene: str, sequence: str) -> ViewMeta:
    path = view_dir / "intrinsics.json"
    data = read_json(path)
    where = f"{path} (scene {scene!r}, sequence {sequence!r}"
    try:
        K = np.asarray(data["K"], float)
        meta = ViewMeta(K, int(data["width"]), int(data["height"]), float(data["fps"]),
                        int(data.get("rotate_upright_cw", 0)))
    except KeyError as err:
        raise InputError(f"{where}, field {err.args[0]!r}): missing") from None
    if K.shape != (3, 3):
        raise InputError(f"{where}, field 'K'): expected a 3x3 matrix")
    if meta.rotation not in _UPRIGHT_AXES:
        raise InputError(f"{where}, field 'rotate_upright_cw'): must be 0, 90, 180 or 270, got {meta.rotation}")
    return meta


def sensor_to_upright(rotation: int) -> np.ndarray:
    """4x4 that turns a sensor camera-to-world into the upright camera's: c2w @ this."""
    out = np.eye(4)
    out[:3, :3] = _UPRIGHT_AXES[rotation]
    return out


def upright_intrinsics(meta: ViewMeta, scale: float) -> tuple[np.ndarray, int, int]:
    """K, width and height of the upright image scaled by ``scale`` (pixel centres at integers)."""
    K, w, h = meta.K, meta.width, meta.height
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    if meta.rotation == 90:
        fx, fy, cx, cy, w, h = fy, fx, h - 1 - cy, cx, h, w
    elif meta.rotation == 180:
        cx, cy = w - 1 - cx, h - 1 - cy
    elif meta.rotation == 270:
        fx, fy, cx, cy, w, h = fy, fx, cy, w - 1 - cx, h, w
    width, height = int(round(w * scale)), int(round(h * scale))
    sx, sy = width / w, height / h
    K_up = np.array([[fx * sx, 0.0, (cx + 0.5) * sx - 0.5], [0.0, fy * sy, (cy + 0.5) * sy - 0.5], [0.0, 0.0, 1.0]])
    return K_up, width, height


def upright(image: np.ndarray, rotation: int, size: tuple[int, int]) -> np.ndarray:
    if rotation:
        image = cv2.rotate(image, _CV2_ROTATION[rotation])
    if image.shape[1::-1] != size:
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    return image


def _video(view_dir: Path, scene: str, sequence: str) -> Path:
    for name in VIDEO_NAMES:
        if (view_dir / name).is_file():
            return view_dir / name
    raise InputError(f"{view_dir} (scene {scene!r}, sequence {sequence!r}): no images/ folder and no video "
                     f"({', '.join(VIDEO_NAMES)})")


def iter_frames(view_dir: Path, scene: str, sequence: str) -> Iterator[np.ndarray]:
    """RGB frames in recording order, from ``images/`` or the view's video."""
    images = sorted((view_dir / "images").glob("*.jpg")) + sorted((view_dir / "images").glob("*.png"))
    if images:
        for path in images:
            yield read_image(path, scene, sequence)
        return
    video = _video(view_dir, scene, sequence)
    capture = cv2.VideoCapture(str(video))
    if not capture.isOpened():
        raise InputError(f"{video} (scene {scene!r}, sequence {sequence!r}): the video cannot be opened")
    try:
        while True:
            ok, frame = capture.read()
            if not ok:
                return
            yield cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    finally:
        capture.release()


def upright_points(xy: np.ndarray, meta: ViewMeta, scale: float) -> np.ndarray:
    """Pixel positions (..., 2) in a stored frame -> in its upright, scaled version."""
    u, v = xy[..., 0], xy[..., 1]
    w, h = meta.width, meta.height
    if meta.rotation == 90:
        u, v, w, h = h - 1 - v, u, h, w
    elif meta.rotation == 180:
        u, v = w - 1 - u, h - 1 - v
    elif meta.rotation == 270:
        u, v, w, h = v, w - 1 - u, h, w
    sx, sy = round(w * scale) / w, round(h * scale) / h
    return np.stack([(u + 0.5) * sx - 0.5, (v + 0.5) * sy - 0.5], -1)
