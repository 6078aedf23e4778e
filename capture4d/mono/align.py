"""Chunks of frames and their alignment into one frame (supplementary eq. 3-4).

Each chunk has camera poses and depth maps in its own arbitrary scale. Adjacent chunks
share ``overlap`` frames; a pixel with depth in both chunks' maps of a shared frame is
one 3D point seen by both, and the similarity (s, R, t) with Y = s R X + t maps the later
chunk's points X onto the earlier chunk's Y (eq. 3; closed form, eq. 4, by Umeyama's SVD).
A RANSAC over minimal samples of three points, then refits on the inliers, keeps wrong
depths (moving people, sky, a bad triangulation) from bending it. Chaining composes the
similarities: every chunk goes into the first chunk's frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Callable

import numpy as np

from ..geometry import rotation_angle_deg, umeyama


@dataclass
class ChunkScene:
    """One chunk of a scene estimator's output, in the chunk's own frame and scale.

    ``frame_ids`` (N,) synchronised frames; ``c2w`` (N, 4, 4) OpenCV axes; ``K`` (3, 3) for the
    image as stored, ``image_size`` (width, height); ``depth`` and ``confidence`` (N, h, w):
    depth along the camera's z in the chunk's units, at any resolution h x w covering the image
    (confidence 0: no depth)."""

    frame_ids: np.ndarray
    c2w: np.ndarray
    K: np.ndarray
    image_size: tuple[int, int]
    depth: np.ndarray
    confidence: np.ndarray


def grow_chunks(
    frames: int, size: int, overlap: int, reconstruct: Callable[[int, int], ChunkScene | None], grow: float = 1.5
) -> list[tuple[tuple[int, int], ChunkScene]]:
    """Chunks of ``size`` of ``frames`` frames (a few more where a short tail would be left), adjacent
    ones sharing ``overlap``, the last one ending at the last frame. ``reconstruct(start, stop)``
    gives the chunk of frames [start, stop), or None where it cannot (structure from motion
    without parallax: a phone panning on the spot); such a chunk grows by ``grow`` until it
    reconstructs, or holds every remaining frame and still does not (an error). Returns
    ((start, stop), chunk) pairs."""
    if not 0 <= overlap < size:
        raise ValueError(f"chunk overlap {overlap} must be at least 0 and less than the chunk size {size}")
    chunks: list[tuple[tuple[int, int], ChunkScene]] = []
    start, length = 0, size
    while True:
        stop = min(start + length, frames)
        if frames - stop < (size - overlap) // 2:  # a short tail joins this chunk, not a near copy of it
            stop = frames
        chunk = reconstruct(start, stop)
        if chunk is None and stop == frames:
            raise RuntimeError(f"frames {start}-{frames - 1} do not reconstruct, even as one chunk of {stop - start}")
        if chunk is None:
            length = int(np.ceil(length * grow))
            continue
        chunks.append(((start, stop), chunk))
        if stop == frames:
            return chunks
        start, length = stop - overlap, size
        start = min(start, max(frames - size, 0))  # the last chunk full size, ending at the last frame


def similarity_matrix(s: float, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The 4x4 matrix of x -> s R x + t."""
    out = np.eye(4)
    out[:3, :3] = s * rotation
    out[:3, 3] = translation
    return out


def split_similarity(matrix: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(s, R, t) of a 4x4 similarity matrix."""
    s = float(np.cbrt(np.linalg.det(matrix[:3, :3])))
    return s, matrix[:3, :3] / s, matrix[:3, 3].copy()


def procrustes(source: np.ndarray, target: np.ndarray, with_scale: bool = True) -> tuple[float, np.ndarray, np.ndarray]:
    """Eq. 3-4: the least-squares (s, R, t) with target ~ s R source + t, points (N, 3) (s = 1
    without scale)."""
    s, rotation, translation = umeyama(source, target, with_scale=with_scale)
    return float(s), rotation, translation


def _residuals(source: np.ndarray, target: np.ndarray, fit: tuple) -> np.ndarray:
    s, rotation, translation = fit
    return np.linalg.norm(target - (s * source @ rotation.T + translation), axis=1)


def robust_procrustes(
    source: np.ndarray,
    target: np.ndarray,
    threshold: float = 0.02,
    iterations: int = 300,
    rng: np.random.Generator | None = None,
    with_scale: bool = True,
    absolute: float | None = None,
) -> tuple[tuple[float, np.ndarray, np.ndarray], np.ndarray]:
    """Eq. 3-4 robust to outliers: RANSAC over three-point samples, inliers within
    ``threshold`` times the target's spread (median distance from its median: the units are
    arbitrary; ``absolute``: within that distance instead), then two refits on the inliers.
    Returns (s, R, t) and the inlier mask."""
    if len(source) < 3:
        raise ValueError(f"{len(source)} corresponding points: Procrustes with scale needs at least 3")
    rng = rng or np.random.default_rng(0)
    spread = float(np.median(np.linalg.norm(target - np.median(target, axis=0), axis=1)))
    limit = absolute if absolute is not None else threshold * max(spread, 1e-12)
    best = np.ones(len(source), bool)
    for _ in range(iterations if len(source) > 3 else 0):
        pick = rng.choice(len(source), 3, replace=False)
        try:
            fit = procrustes(source[pick], target[pick], with_scale)
        except np.linalg.LinAlgError:
            continue
        inliers = _residuals(source, target, fit) < limit
        if inliers.sum() > best.sum() or best.all():
            best = inliers
    if best.sum() < 3:
        best = np.ones(len(source), bool)
    for _ in range(2):
        fit = procrustes(source[best], target[best], with_scale)
        inliers = _residuals(source, target, fit) < limit
        best = inliers if inliers.sum() >= 3 else best
    return procrustes(source[best], target[best], with_scale), best


def pixel_grid(image_size: tuple[int, int], shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Image coordinates (u, v; the first pixel's centre at 0) of the centres of a (h, w) map's cells."""
    width, height = image_size
    rows, cols = shape
    u = (np.arange(cols) + 0.5) * width / cols - 0.5
    v = (np.arange(rows) + 0.5) * height / rows - 0.5
    return np.meshgrid(u, v)


def unproject(
    depth: np.ndarray, K: np.ndarray, image_size: tuple[int, int], c2w: np.ndarray, cells: np.ndarray
) -> np.ndarray:
    """World points (M, 3) of the map cells ``cells`` (M flat indices) of one depth map (h, w)."""
    u, v = (grid.ravel()[cells] for grid in pixel_grid(image_size, depth.shape))
    z = depth.ravel()[cells]
    camera = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], 1)
    return camera @ c2w[:3, :3].T + c2w[:3, 3]


def overlap_points(
    earlier: ChunkScene,
    later: ChunkScene,
    min_confidence: float = 0.0,
    max_points: int = 20000,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Corresponding points of the frames both chunks hold: (later's, earlier's), each (M, 3) in
    its own chunk's frame, from the cells where both depth maps have depth."""
    rng = rng or np.random.default_rng(0)
    shared, rows_a, rows_b = np.intersect1d(earlier.frame_ids, later.frame_ids, return_indices=True)
    sources, targets = [], []
    for a, b in zip(rows_a, rows_b):
        if earlier.depth[a].shape != later.depth[b].shape:
            raise ValueError(f"frame {earlier.frame_ids[a]}: the chunks' depth maps differ in size")
        both = (
            (earlier.confidence[a] > min_confidence)
            & (later.confidence[b] > min_confidence)
            & (earlier.depth[a] > 0)
            & (later.depth[b] > 0)
        )
        cells = np.flatnonzero(both)
        sources.append(unproject(later.depth[b], later.K, later.image_size, later.c2w[b], cells))
        targets.append(unproject(earlier.depth[a], earlier.K, earlier.image_size, earlier.c2w[a], cells))
    source = np.concatenate(sources) if sources else np.zeros((0, 3))
    target = np.concatenate(targets) if targets else np.zeros((0, 3))
    if len(source) > max_points:
        keep = rng.choice(len(source), max_points, replace=False)
        source, target = source[keep], target[keep]
    return source, target


def transform_cameras(matrix: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """Cameras (N, 4, 4) moved by a similarity: rotations stay rotations, centres are scaled."""
    s, rotation, translation = split_similarity(matrix)
    out = c2w.copy()
    out[:, :3, :3] = rotation @ c2w[:, :3, :3]
    out[:, :3, 3] = s * c2w[:, :3, 3] @ rotation.T + translation
    return out


def _boundary(
    earlier: ChunkScene, later: ChunkScene, g_earlier: np.ndarray, g_later: np.ndarray, inliers: np.ndarray
) -> dict:
    """The drift at one chunk boundary, in the first chunk's units: how far the two chunks'
    cameras of the shared frames still disagree once both are in the common frame."""
    _, rows_a, rows_b = np.intersect1d(earlier.frame_ids, later.frame_ids, return_indices=True)
    cam_a = transform_cameras(g_earlier, earlier.c2w[rows_a])
    cam_b = transform_cameras(g_later, later.c2w[rows_b])
    gap = np.linalg.norm(cam_a[:, :3, 3] - cam_b[:, :3, 3], axis=1)
    shared = earlier.frame_ids[rows_a]
    return {
        "shared_frames": [int(shared.min()), int(shared.max())],
        "shared_count": int(len(shared)),
        "points": int(len(inliers)),
        "inlier_ratio": float(inliers.mean()),
        "link_scale": split_similarity(g_later)[0] / split_similarity(g_earlier)[0],
        "scale": split_similarity(g_later)[0],
        "centre_gap_median": float(np.median(gap)),
        "centre_gap_max": float(gap.max()),
        "rotation_gap_median_deg": float(np.median(rotation_angle_deg(cam_a[:, :3, :3], cam_b[:, :3, :3]))),
    }


def chain_chunks(
    chunks: list[ChunkScene],
    threshold: float,
    min_points: int = 30,
    min_confidence: float = 0.0,
    min_inliers: float = 0.0,
    rng: np.random.Generator | None = None,
) -> tuple[list[np.ndarray], list[dict]]:
    """Similarities (4x4) taking each chunk into the first chunk's frame, and the drift report
    per boundary. A boundary with fewer than ``min_points`` corresponding points, or where fewer
    than ``min_inliers`` of them agree with the fit (two chunks whose shapes of the shared scene
    differ: one of them is wrong), is an error."""
    rng = rng or np.random.default_rng(0)
    transforms, boundaries = [np.eye(4)], []
    for k in range(1, len(chunks)):
        source, target = overlap_points(chunks[k - 1], chunks[k], min_confidence, rng=rng)
        if len(source) < min_points:
            raise ValueError(
                f"chunks {k - 1} and {k} (frames {chunks[k].frame_ids[0]}-{chunks[k - 1].frame_ids[-1]}) "
                f"share {len(source)} points with depth in both (need {min_points}): the chunks "
                "cannot be aligned; use a larger chunk overlap"
            )
        fit, inliers = robust_procrustes(source, target, threshold, rng=rng)
        if inliers.mean() < min_inliers:
            shared = np.intersect1d(chunks[k - 1].frame_ids, chunks[k].frame_ids)
            raise ValueError(
                f"chunks {k - 1} and {k} (shared frames {shared.min()}-{shared.max()}): "
                f"{inliers.mean():.0%} of their {len(source)} shared points agree once aligned "
                f"(need {min_inliers:.0%}); "
                "one of them is reconstructed wrong (a phone that hardly moves?)"
            )
        transforms.append(transforms[-1] @ similarity_matrix(*fit))
        boundaries.append(
            {"chunks": [k - 1, k], **_boundary(chunks[k - 1], chunks[k], transforms[-2], transforms[-1], inliers)}
        )
    return transforms, boundaries


def frame_owners(chunks: list[ChunkScene], frames: int) -> np.ndarray:
    """(frames,) the chunk each frame takes its camera and depth from: the chunk holding it
    whose middle is nearest (so a shared frame goes to the chunk it lies deeper in); -1: none."""
    owner = np.full(frames, -1)
    best = np.full(frames, np.inf)
    for k, chunk in enumerate(chunks):
        ids = chunk.frame_ids[(chunk.frame_ids >= 0) & (chunk.frame_ids < frames)]
        middle = 0.5 * (chunk.frame_ids.min() + chunk.frame_ids.max())
        closer = np.abs(ids - middle) < best[ids]
        owner[ids[closer]] = k
        best[ids[closer]] = np.abs(ids[closer] - middle)
    return owner


def to_synchronised(chunk: ChunkScene, start: int, frames: int) -> ChunkScene:
    """The chunk's rows within the synchronised interval, its frame ids counted from ``start``
    (the chunk files hold the view's own frame numbers)."""
    ids = chunk.frame_ids - start
    keep = (ids >= 0) & (ids < frames)
    return ChunkScene(ids[keep], chunk.c2w[keep], chunk.K, chunk.image_size, chunk.depth[keep], chunk.confidence[keep])
