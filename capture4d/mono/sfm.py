"""The built-in scene backend: per-chunk structure from motion with pycolmap (CPU, no network).

Each chunk's frames are reconstructed on their own (SIFT outside the person, exhaustive
matching, incremental mapping with the view's intrinsics held fixed), so every chunk comes
out in its own arbitrary scale and frame, as a network's chunks do. Its depth maps are the
triangulated points' depths splatted on a grid of ``cell_px`` cells (confidence from the
point's track length); a shared frame's SIFT keypoints are the same in both chunks, so their
depths fall in the same cells and give the overlap's corresponding points.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

from ..geometry import invert, pixel_corner_intrinsics
from ..scene.colmap import reconstruct_incremental
from .align import ChunkScene

FULL_TRACK = 5  # a point seen in this many of the chunk's frames has confidence 1


def _stage(frames: dict[int, Path], regions: dict[int, np.ndarray], work: Path) -> tuple[Path, Path]:
    """The chunk's frames (links) and COLMAP masks (white: keep features) in a work folder."""
    images, masks = work / "images", work / "masks"
    images.mkdir(parents=True)
    masks.mkdir()
    for frame, path in frames.items():
        name = f"{frame:06d}{path.suffix}"
        (images / name).symlink_to(Path(path).resolve())
        cv2.imwrite(str(masks / f"{name}.png"), np.where(regions[frame], 0, 255).astype(np.uint8))
    return images, masks


def _depth_map(image, model, image_size: tuple[int, int], cell_px: int) -> tuple[np.ndarray, np.ndarray]:
    """One registered image's triangulated points as (depth, confidence) on the cell grid."""
    width, height = image_size
    rows, cols = -(-height // cell_px), -(-width // cell_px)
    depth, confidence = np.zeros((rows, cols)), np.zeros((rows, cols))
    w2c = image.cam_from_world().matrix()
    for point2D in image.points2D:
        if not point2D.has_point3D():
            continue
        point = model.points3D[point2D.point3D_id]
        z = float(w2c[2, :3] @ point.xyz + w2c[2, 3])
        conf = min(point.track.length(), FULL_TRACK) / FULL_TRACK
        # COLMAP's pixels count from the first pixel's corner: cell j covers [j, j + 1) * width / cols
        col, row = int(point2D.xy[0] * cols / width), int(point2D.xy[1] * rows / height)
        if z > 0 and 0 <= row < rows and 0 <= col < cols and conf > confidence[row, col]:
            depth[row, col], confidence[row, col] = z, conf
    return depth, confidence


def reconstruct_chunk(frames: dict[int, Path], regions: dict[int, np.ndarray], K: np.ndarray,
                      image_size: tuple[int, int], threads: int, max_features: int = 2048,
                      cell_px: int = 4) -> ChunkScene:
    """Structure from motion of one chunk: ``frames`` maps frame ids to image files, ``regions``
    frame ids to (H, W) masks of the person (left out). Frames COLMAP does not register are
    left out of the chunk."""
    corner = pixel_corner_intrinsics(K)
    params = ",".join(f"{v:.6f}" for v in (corner[0, 0], corner[1, 1], corner[0, 2], corner[1, 2]))
    with tempfile.TemporaryDirectory(prefix="mono_sfm_") as tmp:
        images, masks = _stage(frames, regions, Path(tmp))
        model = reconstruct_incremental(images, Path(tmp) / "sfm", threads, max_features, params, masks)
    registered = sorted((int(Path(image.name).stem), image) for image in model.images.values() if image.has_pose)
    if len(registered) < 2:
        raise RuntimeError(f"frames {min(frames)}-{max(frames)}: COLMAP registered {len(registered)} of them")
    maps = [_depth_map(image, model, image_size, cell_px) for _, image in registered]
    c2w = np.stack([invert(np.vstack([image.cam_from_world().matrix(), [0, 0, 0, 1]])) for _, image in registered])
    return ChunkScene(np.array([frame for frame, _ in registered]), c2w, np.asarray(K, float), image_size,
                      np.stack([m[0] for m in maps]), np.stack([m[1] for m in maps]))
