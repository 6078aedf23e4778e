"""The ``simulated`` detector, for synthetic captures only.

It projects the true keypoints (COCO-17 and the feet) into a view and corrupts them as a real
detector would: Gaussian pixel noise, lower confidence and more noise where the
keypoint is hidden (by the scene or by the body itself), random dropouts, and whole
frames with left and right swapped. It stands in for a learned detector so that the
demo runs on a CPU in minutes; every output it writes says ``backend: simulated``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from ..body.skeleton import KEYPOINT_FLIP
from ..geometry import project


@dataclass
class NoiseModel:
    sigma_px: float
    dropout: float  # fraction of keypoints reported missing
    swap_frames: float  # fraction of frames with left and right exchanged
    occluded_sigma_scale: float = 3.0


def _occluded(
    scene_mesh,
    body_vertices,
    body_faces,
    eye: np.ndarray,
    points: np.ndarray,
    tolerance_m: float = 0.04,
    limb_depth_m: float = 0.15,
) -> tuple[np.ndarray, np.ndarray]:
    """(hidden by the scene, hidden by the body) for points seen from ``eye``.

    Keypoints lie inside the body, so the body hides one only when its surface is hit
    more than a limb's depth in front of it (another limb, or the torso from behind).
    """
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(scene_mesh)
    body_id = scene.add_triangles(
        o3d.t.geometry.TriangleMesh(
            o3d.core.Tensor(body_vertices.astype(np.float32)), o3d.core.Tensor(body_faces.astype(np.int32))
        )
    )
    direction = points - eye
    dist = np.linalg.norm(direction, axis=1)
    rays = np.concatenate([np.tile(eye, (len(points), 1)), direction / dist[:, None]], 1).astype(np.float32)
    hit = scene.cast_rays(o3d.core.Tensor(rays))
    t_hit = hit["t_hit"].numpy()
    on_body = hit["geometry_ids"].numpy() == body_id
    return ~on_body & (t_hit < dist - tolerance_m), on_body & (t_hit < dist - limb_depth_m)


def simulate(
    keypoints_world: np.ndarray,
    body_vertices: np.ndarray,
    body_faces: np.ndarray,
    scene_vertices: np.ndarray,
    scene_faces: np.ndarray,
    K: np.ndarray,
    c2w: np.ndarray,
    size: tuple[int, int],
    noise: NoiseModel,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Keypoints (T, J, 3) and person boxes (T, 4: x0, y0, x1, y1) for one view.

    ``keypoints_world`` (T, J, 3) in the KEYPOINTS layout, ``body_vertices`` (T, V, 3) and ``c2w`` (T, 4, 4) are
    per synchronised frame; ``K`` and ``size`` are the upright image's.
    """
    width, height = size
    scene_mesh = o3d.t.geometry.TriangleMesh(
        o3d.core.Tensor(scene_vertices.astype(np.float32)), o3d.core.Tensor(scene_faces.astype(np.int32))
    )
    frames, joints = keypoints_world.shape[:2]
    out = np.zeros((frames, joints, 3))
    boxes = np.zeros((frames, 4))
    for t in range(frames):
        pix, depth = project(keypoints_world[t], K, c2w[t])
        by_scene, by_body = _occluded(scene_mesh, body_vertices[t], body_faces, c2w[t][:3, 3], keypoints_world[t])
        sigma = np.full(joints, noise.sigma_px)
        sigma[by_scene | by_body] *= noise.occluded_sigma_scale
        conf = np.asarray(rng.uniform(0.75, 0.98, joints))
        conf[by_body] = rng.uniform(0.3, 0.6, by_body.sum())
        conf[by_scene] = rng.uniform(0.05, 0.35, by_scene.sum())
        xy = pix + rng.normal(0, 1, (joints, 2)) * sigma[:, None]
        inside = (depth > 0.1) & (xy[:, 0] >= 0) & (xy[:, 0] < width) & (xy[:, 1] >= 0) & (xy[:, 1] < height)
        conf[~inside | (rng.random(joints) < noise.dropout)] = 0.0
        out[t, :, :2] = np.where(conf[:, None] > 0, xy, 0.0)
        out[t, :, 2] = conf
        if rng.random() < noise.swap_frames:
            out[t] = out[t, list(KEYPOINT_FLIP)]
        vpix, vdepth = project(body_vertices[t], K, c2w[t])
        vpix = vpix[vdepth > 0.1]
        if len(vpix):
            lo = np.clip(vpix.min(0), 0, [width - 1, height - 1])
            hi = np.clip(vpix.max(0), 0, [width - 1, height - 1])
            margin = 0.05 * (hi - lo)
            boxes[t] = [*np.clip(lo - margin, 0, None), *np.minimum(hi + margin, [width - 1, height - 1])]
    return out, boxes
