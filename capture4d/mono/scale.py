"""The metric scale (supplementary eq. 6): s = median(z_map / z_SMPL) over sampled points.

z_SMPL is the depth of a body point in the camera, in metres (the body model's size fixes
it); z_map the point map's depth at that point's pixel, in the chained chunks' units. The
points are the body's vertices that face the camera (``body``: for point maps that cover
the person, as a network's do) or the feet's soles (``feet``: for maps of the static scene
only, such as structure from motion's, with the person masked out; the floor under a
standing foot is at the sole's depth), looked up at the nearest map cell with depth within
``search_px`` (for the feet in the same image row: a level camera sees the floor at one
depth along a row, where the nearest cell below the foot is nearer the camera).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

SAMPLES = ("body", "feet")


def front_vertices(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(T, V) whether each camera-frame vertex faces the camera (its normal against its ray)."""
    a, b, c = (vertices[:, faces[:, k]] for k in range(3))
    face_normals = np.cross(b - a, c - a)
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, (slice(None), faces[:, k]), face_normals)  # type: ignore[arg-type]  # numpy's stubs
    return (normals * vertices).sum(-1) < 0


def _nearest_cells(valid: np.ndarray, radius_cells: float, same_row: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """For every cell of a (h, w) map: the flat index of the nearest valid cell (in the same row when
    ``same_row``) and whether it is within reach."""
    if not valid.any():
        return np.zeros(valid.size, int), np.zeros(valid.size, bool)
    sampling = (1e6, 1.0) if same_row else (1.0, 1.0)  # another row is out of reach
    distance, (rows, cols) = ndimage.distance_transform_edt(~valid, sampling=sampling, return_indices=True)
    return (rows * valid.shape[1] + cols).ravel(), (distance <= radius_cells).ravel()


def metric_scale(
    depth: np.ndarray,
    confidence: np.ndarray,
    K: np.ndarray,
    image_size: tuple[int, int],
    points: np.ndarray,
    use: np.ndarray,
    min_confidence: float = 0.0,
    search_px: float = 0.0,
    same_row: bool = False,
) -> dict:
    """Eq. 6. ``depth``, ``confidence`` (T, h, w) per frame in the common units; ``points`` (T, P, 3)
    body points in each frame's camera (metres), ``use`` (T, P) the ones to sample; a point without
    depth at its cell takes the nearest cell's within ``search_px`` (in its row with ``same_row``:
    a level camera sees the floor at one depth along a row). Returns the scale (units per metre)
    with the number of points and frames used and the ratios' spread."""
    width, height = image_size
    rows, cols = depth.shape[1:]
    cell = max(width / cols, height / rows)
    ratios, frames = [], 0
    for t in range(len(depth)):
        z = points[t, :, 2]
        keep = use[t] & (z > 0.05)
        if not keep.any():
            continue
        u = K[0, 0] * points[t, keep, 0] / z[keep] + K[0, 2]
        v = K[1, 1] * points[t, keep, 1] / z[keep] + K[1, 2]
        inside = (u > -0.5) & (u < width - 0.5) & (v > -0.5) & (v < height - 0.5)
        col = np.clip(((u + 0.5) * cols / width).astype(int), 0, cols - 1)
        row = np.clip(((v + 0.5) * rows / height).astype(int), 0, rows - 1)
        nearest, reach = _nearest_cells(
            (depth[t] > 0) & (confidence[t] > min_confidence), search_px / cell + 0.5, same_row
        )
        flat = row * cols + col
        hit = inside & reach[flat]
        if hit.any():
            frames += 1
            ratios.append(depth[t].ravel()[nearest[flat[hit]]] / z[keep][hit])
    if not ratios:
        raise ValueError("no sampled body point has a depth in the point maps: the metric scale is unknown")
    ratio = np.concatenate(ratios)
    scale = float(np.median(ratio))
    p25, p75 = np.percentile(ratio, [25, 75])
    return {
        "scale": scale,
        "points": int(len(ratio)),
        "frames": frames,
        "p25": float(p25),
        "p75": float(p75),
        "relative_iqr": float((p75 - p25) / scale),
        "relative_mad": float(np.median(np.abs(ratio - scale)) / scale),
    }


def sample_points(
    vertices: np.ndarray, faces: np.ndarray, foot_vertices: np.ndarray, valid: np.ndarray, mode: str, step: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 6's body points (T, P, 3) in each camera and which to use (T, P): every ``step``-th
    vertex facing the camera (``body``), or the feet's heel and toe points (``feet``); frames
    not ``valid`` are not used."""
    if mode == "feet":
        points = vertices[:, foot_vertices]
        return points, np.repeat(valid[:, None], points.shape[1], 1)
    if mode != "body":
        raise ValueError(f"unknown sampling {mode!r}: expected one of {SAMPLES}")
    return vertices[:, ::step], front_vertices(vertices, faces)[:, ::step] & valid[:, None]
