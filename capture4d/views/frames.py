"""A phone's recorded frames turned upright and scaled, with the intrinsics of the stored image.

Phones held upright record with a landscape sensor; the recorder writes sensor-oriented
frames and says by how much to turn them (``rotate_upright_cw`` in ``intrinsics.json``).
Turning a frame also turns the camera's axes, so the same rotation is applied to the
intrinsics and, through :func:`sensor_to_upright`, to every camera pose.

A frame keeps its identity: its number comes from its file name (``images/000250.jpg`` is
frame 250) or from its timestamp in the video, never from its position in a listing, so a
deleted or dropped frame is a gap with known numbers rather than a shift of every later frame.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Iterator

import cv2
import numpy as np

from ..io import InputError, describe, read_image, read_json, write_image

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")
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
    """The recording's intrinsics, checked: a 3x3 K with positive focal lengths, the principal
    point inside the image, a positive size and frame rate, an upright turn of 0/90/180/270."""
    path = view_dir / "intrinsics.json"
    data = read_json(path)

    def fail(field, problem):
        raise InputError(f"{describe(path, scene, sequence, field)}: {problem}")

    if not isinstance(data, dict):
        fail(None, "expected a JSON object with K, width, height and fps")
    for key in ("K", "width", "height", "fps"):
        if key not in data:
            fail(key, "missing")
    try:
        K = np.asarray(data["K"], float)
    except (TypeError, ValueError):
        fail("K", "not a numeric matrix")
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        fail("K", "expected a finite 3x3 matrix")
    values = {}
    for key in ("width", "height", "fps", "rotate_upright_cw"):
        value = data.get(key, 0)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            fail(key, f"expected a number, got {value!r}")
        if key != "fps" and value != int(value):
            fail(key, f"expected a whole number, got {value!r}")
        values[key] = value
    meta = ViewMeta(
        K, int(values["width"]), int(values["height"]), float(values["fps"]), int(values["rotate_upright_cw"])
    )
    for key in ("width", "height", "fps"):
        if values[key] <= 0:
            fail(key, f"must be positive, got {values[key]!r}")
    if meta.rotation not in _UPRIGHT_AXES:
        fail("rotate_upright_cw", f"must be 0, 90, 180 or 270, got {meta.rotation}")
    problem = _intrinsics_problem(K, meta.width, meta.height)
    if problem:
        fail("K", problem)
    return meta


def _intrinsics_problem(K: np.ndarray, width: int, height: int) -> str | None:
    """What is wrong with a pinhole K for a width x height image, or None."""
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        return f"focal lengths must be positive, got fx={K[0, 0]:g}, fy={K[1, 1]:g}"
    if not np.allclose(K[2], [0, 0, 1]) or K[1, 0] != 0:
        return f"expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got {K.tolist()}"
    if not (0 <= K[0, 2] < width and 0 <= K[1, 2] < height):
        return f"principal point ({K[0, 2]:g}, {K[1, 2]:g}) outside the {width}x{height} image"
    return None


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
    """The frame turned upright and scaled to ``size`` (the recorded size is checked where it is read)."""
    if rotation:
        image = cv2.rotate(image, _CV2_ROTATION[rotation])
    if image.shape[1::-1] != size:
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    return image


def find_video(view_dir: Path, scene: str, sequence: str) -> Path:
    for name in VIDEO_NAMES:
        if (view_dir / name).is_file():
            return view_dir / name
    raise InputError(
        f"{describe(view_dir, scene, sequence)}: no images/ folder and no video ({', '.join(VIDEO_NAMES)})"
    )


def frame_number(path: Path, scene: str, sequence: str) -> int:
    """The frame number in an image's name: its last run of digits (``000250.jpg``, ``frame_250.png``)."""
    match = re.search(r"(\d+)$", path.stem)
    if not match:
        raise InputError(
            f"{describe(path, scene, sequence)}: the file name holds no frame number "
            "(name images by frame, e.g. 000250.jpg)"
        )
    return int(match.group(1))


def numbered_images(view_dir: Path, scene: str, sequence: str) -> dict[int, Path]:
    """The images of ``images/`` by frame number (empty when there is no such folder)."""
    folder = view_dir / "images"
    numbered: dict[int, Path] = {}
    for path in sorted(folder.iterdir()) if folder.is_dir() else []:
        if path.suffix.lower() not in IMAGE_SUFFIXES:
            continue
        number = frame_number(path, scene, sequence)
        if number in numbered:
            raise InputError(f"{describe(path, scene, sequence)}: frame {number} is also {numbered[number].name}")
        numbered[number] = path
    return dict(sorted(numbered.items()))


def iter_frames(
    view_dir: Path, scene: str, sequence: str, size: tuple[int, int] | None = None
) -> Iterator[tuple[int, np.ndarray]]:
    """(frame number, RGB frame) in frame order, from ``images/`` or the view's video; every
    image decoded completely and, given ``size`` (width, height), of that size."""
    images = numbered_images(view_dir, scene, sequence)
    if images:
        for number, path in images.items():
            yield number, read_image(path, scene, sequence, size)
        return
    yield from _video_frames(find_video(view_dir, scene, sequence), scene, sequence, size)


def _video_frames(video: Path, scene: str, sequence: str, size) -> Iterator[tuple[int, np.ndarray]]:
    """Decoded frames numbered by their timestamps (a frame the phone dropped leaves a gap)."""
    capture = cv2.VideoCapture(str(video))
    if not capture.isOpened():
        raise InputError(f"{describe(video, scene, sequence)}: the video cannot be opened")
    fps = capture.get(cv2.CAP_PROP_FPS)
    try:
        first, last = None, -1
        while True:
            ok, frame = capture.read()
            if not ok:
                return
            ms = capture.get(cv2.CAP_PROP_POS_MSEC)
            first = ms if first is None else first
            number = int(round((ms - first) * fps / 1000.0)) if fps > 0 else last + 1
            if number <= last:
                raise InputError(
                    f"{describe(video, scene, sequence)}: two frames at timestamp {ms:.1f} ms "
                    f"(frame {number} at {fps:g} fps)"
                )
            if size is not None and frame.shape[1::-1] != tuple(size):
                raise InputError(
                    f"{describe(video, scene, sequence)}: frame {number} is {frame.shape[1]}x"
                    f"{frame.shape[0]}, expected {size[0]}x{size[1]}"
                )
            last = number
            yield number, cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    finally:
        capture.release()


def gaps(numbers, n_frames: int) -> list[tuple[int, int]]:
    """(first, last) frame of every run of frames 0..n_frames-1 not in ``numbers``."""
    present = np.isin(np.arange(n_frames), numbers)
    edges = np.diff(np.concatenate([[1], present.astype(int), [1]]))
    return [(int(a), int(b) - 1) for a, b in zip(np.where(edges == -1)[0], np.where(edges == 1)[0])]


def describe_gaps(holes: list[tuple[int, int]], at_most: int = 8) -> str:
    """'250, 300-311' for the longest ``at_most`` gaps, in frame order."""
    longest = sorted(sorted(holes, key=lambda h: h[0] - h[1])[:at_most])
    text = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in longest)
    return text + (f" and {len(holes) - at_most} shorter gaps" if len(holes) > at_most else "")


def fill_source(frame: int, before: int, after: int) -> int:
    """The recorded frame that stands in for a missing one: the nearer neighbour (the earlier on a tie)."""
    return before if frame - before <= after - frame else after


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


def write_upright_frames(
    staging: Path, view_dir: Path, meta: ViewMeta, size: tuple[int, int], jpeg_quality: int, where: tuple[str, str]
) -> tuple[list[int], dict[int, int]]:
    """Write every raw frame into ``staging``; (the recorded frame numbers, {filled frame: its source})."""
    recorded: list[int] = []
    filled: dict[int, int] = {}

    def write(frame: int, image: np.ndarray) -> None:
        write_image(staging / f"{frame:06d}.jpg", image, jpeg_quality)

    previous: tuple[int, np.ndarray] | None = None  # (frame number, upright image) of the last recorded frame
    for number, frame in iter_frames(view_dir, where[0], where[1], (meta.width, meta.height)):
        image = upright(frame, meta.rotation, size)
        for missing in range(previous[0] + 1 if previous else 0, number):
            if previous is not None and fill_source(missing, previous[0], number) == previous[0]:
                write(missing, previous[1])
                filled[missing] = previous[0]
            else:
                write(missing, image)
                filled[missing] = number
        write(number, image)
        recorded.append(number)
        previous = (number, image)
    return recorded, filled


def check_gaps(recorded: list[int], filled: dict, max_gap_frames: int, view_dir: Path, where: tuple) -> None:
    if not recorded:
        raise InputError(f"{describe(view_dir, *where)}: the view has no frames")
    holes = gaps(recorded, recorded[-1] + 1)
    longest = max((b - a + 1 for a, b in holes), default=0)
    if longest > max_gap_frames:
        raise InputError(
            f"{describe(view_dir, *where)}: frames {describe_gaps(holes)} are missing "
            f"({len(filled)} of {recorded[-1] + 1}; the longest gap is {longest} frames, "
            f"views.max_gap_frames allows {max_gap_frames})"
        )
