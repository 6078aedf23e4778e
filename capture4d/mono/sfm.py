"""The built-in scene backend: per-chunk structure from motion with pycolmap (CPU, no network).

Each chunk's frames are reconstructed on their own (SIFT outside the person, exhaustive
matching, incremental mapping with the view's intrinsics held fixed), so every chunk comes
out in its own arbitrary scale and frame, as a network's chunks do. Its depth maps are the
triangulated points' depths splatted on a grid of ``cell_px`` cells (confidence from the
point's track length); a shared frame's SIFT keypoints are the same in both chunks, so their
depths fall in the same cells and give the overlap's corresponding points.
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path

import cv2
import numpy as np

from ..geometry import invert, pixel_corner_intrinsics
from ..io import read_image
from ..scene.colmap import reconstruct_incremental
from .align import ChunkScene, grow_chunks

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


def reconstruct_chunk(
    frames: dict[int, Path],
    regions: dict[int, np.ndarray],
    K: np.ndarray,
    image_size: tuple[int, int],
    threads: int,
    max_features: int = 2048,
    cell_px: int = 4,
    sequential_overlap: int = 0,
    init_min_tri_angle: float = 4.0,
) -> ChunkScene:
    """Structure from motion of one chunk: ``frames`` maps frame ids to image files, ``regions``
    frame ids to (H, W) masks of the person (left out). Frames COLMAP does not register are
    left out of the chunk."""
    corner = pixel_corner_intrinsics(K)
    params = ",".join(f"{v:.6f}" for v in (corner[0, 0], corner[1, 1], corner[0, 2], corner[1, 2]))
    with tempfile.TemporaryDirectory(prefix="mono_sfm_") as tmp:
        images, masks = _stage(frames, regions, Path(tmp))
        model = reconstruct_incremental(
            images, Path(tmp) / "sfm", threads, max_features, params, masks, sequential_overlap, init_min_tri_angle
        )
    registered = sorted((int(Path(image.name).stem), image) for image in model.images.values() if image.has_pose)
    if len(registered) < 2:
        raise RuntimeError(f"frames {min(frames)}-{max(frames)}: COLMAP registered {len(registered)} of them")
    maps = [_depth_map(image, model, image_size, cell_px) for _, image in registered]
    c2w = np.stack([invert(np.vstack([image.cam_from_world().matrix(), [0, 0, 0, 1]])) for _, image in registered])
    return ChunkScene(
        np.array([frame for frame, _ in registered]),
        c2w,
        np.asarray(K, float),
        image_size,
        np.stack([m[0] for m in maps]),
        np.stack([m[1] for m in maps]),
    )


def reconstruct_chunks(
    frames: dict[int, Path],
    regions,
    K: np.ndarray,
    image_size: tuple[int, int],
    size: int,
    overlap: int,
    threads: int,
    max_features: int,
    cell_px: int,
    sequential_overlap: int = 10,
) -> list[ChunkScene]:
    """Chunks of ``size`` of the ``frames`` (frame id -> image), adjacent ones sharing ``overlap``
    (``align.grow_chunks``: a chunk whose first and last frames differ by a pure rotation, which
    does not reconstruct, or registers fewer than half its frames, grows). ``regions`` gives a
    frame's person mask (a function of the frame id)."""
    log = logging.getLogger("capture4d")
    ids = np.array(sorted(frames))

    def attempt(start: int, stop: int) -> ChunkScene | None:
        picked = ids[start:stop]
        first, last = (read_image(frames[f]) for f in (picked[0], picked[-1]))
        if pure_rotation(first, last, K, ~regions(picked[0]), ~regions(picked[-1])):
            log.info("frames %d-%d: the camera only turned (no parallax)", picked[0], picked[-1])
            return None
        try:
            chunk = reconstruct_chunk(
                {int(f): frames[f] for f in picked},
                {int(f): regions(f) for f in picked},
                K,
                image_size,
                threads,
                max_features,
                cell_px,
                sequential_overlap,
            )
        except RuntimeError:
            chunk = None
        registered = 0 if chunk is None else len(chunk.frame_ids)
        log.info(
            "frames %d-%d: %d of %d registered, %d depth cells",
            picked[0],
            picked[-1],
            registered,
            len(picked),
            0 if chunk is None else int((chunk.confidence > 0).sum()),
        )
        return chunk if registered >= len(picked) / 2 else None

    return [chunk for _, chunk in grow_chunks(len(ids), size, overlap, attempt)]


def pure_rotation(
    image_a: np.ndarray,
    image_b: np.ndarray,
    K: np.ndarray,
    keep_a: np.ndarray,
    keep_b: np.ndarray,
    max_deg: float = 0.5,
    max_skew: float = 0.03,
    max_features: int = 1500,
) -> bool:
    """Whether the camera only turned between two frames (no parallax: structure from motion can
    find no depth): one homography explains the SIFT matches (75th percentile within ``max_deg``)
    and it is a rotation, K^-1 H K orthogonal (its singular values within ``max_skew``; a plane
    seen from two places is explained by a homography too, not by a rotation). ``keep_a``,
    ``keep_b``: (H, W) where features may be taken (outside the person)."""
    sift = cv2.SIFT_create(max_features)  # type: ignore[attr-defined]  # OpenCV's stubs lack it
    found = [
        sift.detectAndCompute(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), keep.astype(np.uint8) * 255)
        for image, keep in ((image_a, keep_a), (image_b, keep_b))
    ]
    if any(descriptors is None or len(descriptors) < 20 for _, descriptors in found):
        return False  # too little to tell: let structure from motion try
    pairs = cv2.BFMatcher().knnMatch(found[0][1], found[1][1], k=2)
    good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < 0.8 * p[1].distance]
    a = np.array([found[0][0][m.queryIdx].pt for m in good], np.float32).reshape(-1, 2)
    b = np.array([found[1][0][m.trainIdx].pt for m in good], np.float32).reshape(-1, 2)
    H = cv2.findHomography(a, b, cv2.RANSAC, 2.0)[0] if len(good) >= 20 else None
    if H is None:
        return False
    off = np.percentile(np.linalg.norm(cv2.perspectiveTransform(a[:, None], H)[:, 0] - b, axis=1), 75)
    singular = np.linalg.svd(np.linalg.inv(K) @ H @ K, compute_uv=False)
    return bool(np.degrees(np.arctan(off / K[0, 0])) < max_deg and singular[0] / singular[-1] - 1 < max_skew)
