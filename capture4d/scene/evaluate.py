"""Scene mesh accuracy against a ground-truth mesh: chamfer distance and F-score.

The ground truth is cut to the surface the scan could see (in some camera's view,
unoccluded, within the depth range), so unscanned surfaces, such as a ceiling that
no frame looked at, do not count as missing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import open3d as o3d

from ..geometry import world_to_camera
from ..sheet import marker_positions


def sample_surface(vertices: np.ndarray, faces: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Points uniformly distributed over a triangle mesh's area."""
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    pick = rng.choice(len(faces), size=count, p=area / area.sum())
    r1, r2 = rng.random(count), rng.random(count)
    flip = r1 + r2 > 1
    r1[flip], r2[flip] = 1 - r1[flip], 1 - r2[flip]
    t = tri[pick]
    return t[:, 0] + r1[:, None] * (t[:, 1] - t[:, 0]) + r2[:, None] * (t[:, 2] - t[:, 0])


def visible_from(
    points: np.ndarray,
    vertices: np.ndarray,
    faces: np.ndarray,
    cameras,
    depth_trunc_m: float,
    tolerance_m: float = 0.01,
) -> np.ndarray:
    """Mask of points seen, unoccluded, by at least one camera ``(K, c2w, width, height)``."""
    scene = _raycasting_scene(vertices, faces)
    seen = np.zeros(len(points), bool)
    for K, c2w, width, height in cameras:
        cam = world_to_camera(points, c2w)
        z = cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = K[0, 0] * cam[:, 0] / z + K[0, 2]
            v = K[1, 1] * cam[:, 1] / z + K[1, 2]
        inside = (~seen) & (z > 0.05) & (z <= depth_trunc_m) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
        idx = np.where(inside)[0]
        if not len(idx):
            continue
        origin = c2w[:3, 3]
        direction = points[idx] - origin
        dist = np.linalg.norm(direction, axis=1)
        rays = np.concatenate([np.tile(origin, (len(idx), 1)), direction / dist[:, None]], 1).astype(np.float32)
        t_hit = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
        seen[idx[t_hit >= dist - tolerance_m]] = True
    return seen


def _raycasting_scene(vertices: np.ndarray, faces: np.ndarray) -> o3d.t.geometry.RaycastingScene:
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.t.geometry.TriangleMesh(
            o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.int32))
        )
    )
    return scene


def distance_to_mesh(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Exact unsigned distance from each point to the nearest triangle."""
    scene = _raycasting_scene(vertices, faces)
    return scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy().astype(np.float64)


def mesh_accuracy(
    pred_points: np.ndarray,
    pred_mesh: tuple[np.ndarray, np.ndarray],
    truth_points: np.ndarray,
    truth_mesh: tuple[np.ndarray, np.ndarray],
    thresholds_m=(0.02, 0.05),
) -> dict:
    """Chamfer (mean of accuracy and completeness), and precision/recall/F-score per threshold.

    Distances go from sampled points to the other mesh's triangles, so the figures do
    not depend on how densely the surfaces were sampled. Accuracy: predicted points
    to the true mesh. Completeness: the (visible) true points to the predicted mesh.
    """
    to_truth = distance_to_mesh(pred_points, *truth_mesh)
    to_pred = distance_to_mesh(truth_points, *pred_mesh)
    out = {
        "accuracy_m": float(to_truth.mean()),
        "completeness_m": float(to_pred.mean()),
        "chamfer_m": float(0.5 * (to_truth.mean() + to_pred.mean())),
    }
    for tau in thresholds_m:
        precision = float((to_truth < tau).mean())
        recall = float((to_pred < tau).mean())
        key = f"{round(tau * 100)}cm"
        out[f"precision_{key}"] = precision
        out[f"recall_{key}"] = recall
        out[f"fscore_{key}"] = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return out


def marker_errors(detected_path: str | Path, truth_path: str | Path, scene: str) -> dict:
    """Distance of each detected marker from its true position; true markers not found are listed."""
    truth = marker_positions(truth_path, scene)
    found = marker_positions(detected_path, scene)
    errors = {str(i): float(np.linalg.norm(found[i] - truth[i])) for i in sorted(truth) if i in found}
    return {
        "marker_error_m": errors,
        "markers_missed": sorted(set(truth) - set(found)),
        "markers_spurious": sorted(set(found) - set(truth)),
    }
