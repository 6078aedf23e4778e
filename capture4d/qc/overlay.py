"""The fitted body drawn into the frames, for checking a capture by eye.

Each view gets the body mesh (a shaded, semi-transparent fill drawn back to front),
the SMPL skeleton (left side orange, right side magenta), the 2D keypoints coloured by
confidence (red low, green high) and a label. :func:`write_overlay_video` puts the views
side by side into an H.264 MP4 that browsers play. Images are RGB uint8 and drawn on in
place; cameras are ``K`` and camera-to-world ``c2w`` with OpenCV axes.
"""

from __future__ import annotations

from pathlib import Path
from collections.abc import Iterable, Sequence

import cv2
import imageio_ffmpeg
import numpy as np

from ..body.skeleton import SMPL_JOINTS, SMPL_PARENTS
from ..geometry import project, world_to_camera
from ..io import atomic_path

MESH_RGB = (140, 235, 210)
LEFT_RGB, RIGHT_RGB, CENTRE_RGB = (255, 150, 0), (230, 60, 200), (255, 255, 255)
NEAR_M = 0.05  # nothing closer to the camera than this is drawn
_SHIFT = 4  # sub-pixel bits for OpenCV's drawing functions
_MAX_PX = 1e6  # keeps near-plane projections inside int32 after the shift


def output_size(width: int, height: int, max_height: int) -> tuple[int, int]:
    """Width and height of a frame scaled down to at most ``max_height`` (never up)."""
    if height <= max_height:
        return width, height
    return max(1, round(width * max_height / height)), max_height


def scale_intrinsics(K: np.ndarray, size: tuple[int, int], new_size: tuple[int, int]) -> np.ndarray:
    """``K`` of an image resized from ``size`` to ``new_size`` (width, height; pixel centres at integers)."""
    sx, sy = new_size[0] / size[0], new_size[1] / size[1]
    out = np.array(K, float)
    out[0, 0], out[0, 2] = K[0, 0] * sx, (K[0, 2] + 0.5) * sx - 0.5
    out[1, 1], out[1, 2] = K[1, 1] * sy, (K[1, 2] + 0.5) * sy - 0.5
    return out


def scale_points(xy: np.ndarray, size: tuple[int, int], new_size: tuple[int, int]) -> np.ndarray:
    """Pixel positions (..., 2) in an image resized from ``size`` to ``new_size``."""
    scale = np.array(new_size, float) / np.array(size, float)
    return (xy + 0.5) * scale - 0.5


def _fixed(pixels: np.ndarray) -> np.ndarray:
    """Pixel positions as int32 in OpenCV's ``shift`` fixed point."""
    return np.round(np.clip(pixels, -_MAX_PX, _MAX_PX) * (1 << _SHIFT)).astype(np.int32)


def _width(image: np.ndarray) -> int:
    """Line width for the image's size: 2 px at 640 rows."""
    return max(1, round(image.shape[0] / 320))


def draw_mesh(
    image: np.ndarray,
    vertices: np.ndarray,
    faces: np.ndarray,
    K: np.ndarray,
    c2w: np.ndarray,
    alpha: float = 0.5,
    rgb: tuple[int, int, int] = MESH_RGB,
) -> None:
    """Blend the mesh into ``image``: faces towards the camera, shaded by a light at the camera,
    filled back to front (painter's order)."""
    tri = world_to_camera(vertices, c2w)[faces]  # (F, 3, 3) camera coordinates
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    centre = tri.mean(1)
    facing = -np.einsum("fi,fi->f", normal, centre)  # > 0: the face looks at the camera
    keep = (facing > 0) & (tri[..., 2].min(1) > NEAR_M)
    if not keep.any():
        return
    tri, normal, centre, facing = tri[keep], normal[keep], centre[keep], facing[keep]
    shade = facing / (np.linalg.norm(normal, axis=1) * np.linalg.norm(centre, axis=1))
    order = np.argsort(-centre[:, 2])
    pixels = tri[order] @ K.T
    polygons = _fixed(pixels[..., :2] / pixels[..., 2:])
    colours = (np.asarray(rgb) * (0.35 + 0.65 * shade[order, None])).astype(int).tolist()
    layer = image.copy()
    for polygon, colour in zip(polygons, colours):
        cv2.fillConvexPoly(layer, polygon, colour, cv2.LINE_8, _SHIFT)
    cv2.addWeighted(layer, alpha, image, 1.0 - alpha, 0.0, dst=image)


def _side_rgb(name: str) -> tuple[int, int, int]:
    if name.startswith("left_"):
        return LEFT_RGB
    return RIGHT_RGB if name.startswith("right_") else CENTRE_RGB


def draw_skeleton(
    image: np.ndarray,
    joints: np.ndarray,
    K: np.ndarray,
    c2w: np.ndarray,
    parents: Sequence[int] = SMPL_PARENTS,
    names: Sequence[str] = SMPL_JOINTS,
) -> None:
    """Bones from each joint (J, 3) to its parent, coloured by body side, with a dot per joint."""
    pixels, depth = project(joints, K, c2w)
    points = _fixed(pixels)
    width = _width(image)
    for j, parent in enumerate(parents):
        if parent >= 0 and depth[j] > NEAR_M and depth[parent] > NEAR_M:
            cv2.line(image, points[j], points[parent], _side_rgb(names[j]), width, cv2.LINE_AA, _SHIFT)
    for j in np.flatnonzero(depth > NEAR_M).tolist():
        cv2.circle(image, points[j], width << _SHIFT, _side_rgb(names[j]), -1, cv2.LINE_AA, _SHIFT)


def draw_keypoints(image: np.ndarray, keypoints: np.ndarray) -> None:
    """2D keypoints (K, 3) x, y, confidence as dots from red (0) to green (1); confidence 0 is not drawn."""
    radius = (_width(image) + 1) << _SHIFT
    for x, y, conf in keypoints:
        if conf > 0:
            centre = tuple(_fixed(np.array([x, y])).tolist())
            colour = (int(255 * (1 - min(conf, 1.0))), int(255 * min(conf, 1.0)), 0)
            cv2.circle(image, centre, radius + (1 << _SHIFT), (0, 0, 0), -1, cv2.LINE_AA, _SHIFT)
            cv2.circle(image, centre, radius, colour, -1, cv2.LINE_AA, _SHIFT)


def draw_label(image: np.ndarray, text: str) -> None:
    """``text`` in white on a dark box in the top left corner."""
    scale = max(0.4, image.shape[0] / 1000)
    thickness = max(1, round(scale * 2))
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
    pad = max(2, h // 3)
    cv2.rectangle(image, (0, 0), (w + 2 * pad, h + base + 2 * pad), (0, 0, 0), -1)
    cv2.putText(image, text, (pad, pad + h), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), thickness, cv2.LINE_AA)


def draw_overlay(
    image: np.ndarray,
    K: np.ndarray,
    c2w: np.ndarray,
    vertices: np.ndarray,
    faces: np.ndarray,
    joints: np.ndarray,
    keypoints: np.ndarray,
    label: str,
    alpha: float = 0.5,
) -> None:
    """Mesh, skeleton, keypoints and label, in that order (the keypoints stay visible)."""
    draw_mesh(image, vertices, faces, K, c2w, alpha)
    draw_skeleton(image, joints, K, c2w)
    draw_keypoints(image, keypoints)
    draw_label(image, label)


def side_by_side(images: Sequence[np.ndarray]) -> np.ndarray:
    """Images next to each other at the smallest one's height, padded black to even sides (yuv420p)."""
    height = min(image.shape[0] for image in images)
    row = np.hstack(
        [
            image
            if image.shape[0] == height
            else cv2.resize(
                image, (max(1, round(image.shape[1] * height / image.shape[0])), height), interpolation=cv2.INTER_AREA
            )
            for image in images
        ]
    )
    return np.pad(row, ((0, row.shape[0] % 2), (0, row.shape[1] % 2), (0, 0)))


def write_overlay_video(
    path: str | Path, frames: Iterable[Sequence[np.ndarray]], fps: float, crf: int, preset: str
) -> int:
    """Write each item of ``frames`` (one RGB image per view) side by side as H.264 (yuv420p,
    ``+faststart``, x264's speed ``preset``) to ``path``, atomically; returns the number of frames written."""
    writer, size, count = None, (0, 0), 0
    with atomic_path(path) as tmp:
        try:
            for views in frames:
                image = side_by_side(views)
                if writer is None:
                    size = image.shape[1::-1]
                    writer = imageio_ffmpeg.write_frames(
                        str(tmp),
                        size,
                        fps=fps,
                        codec="libx264",
                        pix_fmt_out="yuv420p",
                        quality=None,
                        macro_block_size=1,
                        output_params=["-crf", str(crf), "-preset", preset, "-movflags", "+faststart"],
                    )
                    writer.send(None)
                if image.shape[1::-1] != size:
                    raise ValueError(
                        f"frame {count} is {image.shape[1]}x{image.shape[0]}, the video {size[0]}x{size[1]}"
                    )
                writer.send(np.ascontiguousarray(image, dtype=np.uint8).tobytes())
                count += 1
        finally:
            if writer is not None:
                writer.close()
        if not count:
            raise ValueError(f"{path}: no frames to write")
    return count
