"""From chained chunks and per-frame bodies to a metric body and cameras in the scan's world.

The chained cameras are in the first chunk's units; eq. 6's scale (units per metre) makes
them metric. The body, metric in each frame's camera, goes into that frame with the
section 1.2 formula (orientation rotated, pelvis moved, translation through the pelvis
offset). The scan's world then comes from the view's frames that were registered into the
scene's sparse model (their 2D-3D matches, from ``register_views``): a rigid transform
(optionally a similarity) fitted robustly to those cameras.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from ..body.lbs import BodyModel
from ..geometry import invert, pixel_corner_intrinsics, rigid
from ..human.contact import move_body, transform_body
from ..views.trajectory import fill
from .align import ChunkScene, frame_owners, robust_procrustes, similarity_matrix, split_similarity, transform_cameras
from .human import camera_translation, pelvis_rest

AXIS_M = 0.3  # a camera counts in the scene fit as its centre and three points this far along its axes


def chained(chunks: list[ChunkScene], transforms: list[np.ndarray], frames: int) -> dict[str, np.ndarray]:
    """Per frame, from the chunk that owns it (``frame_owners``): the camera in the common frame,
    its depth map in the common units (depth times the chunk's scale), and whether it has one.
    Frames no chunk holds get cameras interpolated between their neighbours (slerp, linear)."""
    owner = frame_owners(chunks, frames)
    have = np.flatnonzero(owner >= 0)
    if len(have) < 2:
        raise ValueError(f"the chunks hold {len(have)} of the {frames} frames: nothing to chain")
    shape = chunks[0].depth.shape[1:]
    c2w = np.zeros((len(have), 4, 4))
    depth, confidence = np.zeros((frames, *shape)), np.zeros((frames, *shape))
    for k, (chunk, transform) in enumerate(zip(chunks, transforms)):
        rows = np.flatnonzero((chunk.frame_ids < frames) & (owner[chunk.frame_ids.clip(0, frames - 1)] == k))
        ids = chunk.frame_ids[rows]
        c2w[np.searchsorted(have, ids)] = transform_cameras(transform, chunk.c2w[rows])
        depth[ids] = chunk.depth[rows] * split_similarity(transform)[0]
        confidence[ids] = chunk.confidence[rows]
    cameras, report = fill(have, c2w, frames)
    return {
        "c2w": cameras,
        "depth": depth,
        "confidence": confidence,
        "has_map": owner >= 0,
        "owner": owner,
        "interpolated": report["filled"] + report["held_at_ends"],
    }


def camera_bodies(model: BodyModel, human: dict) -> dict[str, np.ndarray]:
    """The bodies in each frame's camera (metres): parameters, ``vertices``, ``joints``."""
    pelvis = pelvis_rest(model, human["betas"])
    transl = camera_translation(human["cam"], pelvis, human["K"])
    body = {
        "global_orient": human["global_orient"],
        "body_pose": human["body_pose"],
        "betas": human["betas"],
        "transl": transl,
    }
    return {**body, **model.pose(body)}


def metric_cameras(c2w: np.ndarray, scale: float) -> np.ndarray:
    """Cameras in the common frame with their centres in metres (``scale``: units per metre)."""
    out = c2w.copy()
    out[:, :3, 3] /= scale
    return out


def bodies_in_frame(model: BodyModel, body: dict, c2w: np.ndarray) -> dict[str, np.ndarray]:
    """Camera-frame bodies moved by each frame's camera (metric c2w) into the cameras' frame."""
    pelvis = pelvis_rest(model, body["betas"])
    orient, transl = np.zeros_like(body["global_orient"]), np.zeros_like(body["transl"])
    for t in range(len(c2w)):
        rest = pelvis[t] if pelvis.ndim == 2 else pelvis
        orient[t : t + 1], transl[t : t + 1] = transform_body(
            c2w[t], body["global_orient"][t : t + 1], body["transl"][t : t + 1], rest
        )
    moved = {"global_orient": orient, "body_pose": body["body_pose"], "betas": body["betas"], "transl": transl}
    posed = model.pose(moved)
    with torch.no_grad():
        feet = model.feet(torch.as_tensor(posed["vertices"])).numpy()
    return {**moved, "joints": posed["joints"], "feet": feet}


def anchor_cameras(
    registration: dict[str, np.ndarray], K: np.ndarray, start: int, frames: int
) -> dict[int, np.ndarray]:
    """The view's frames registered into the scene's sparse model (``register_views``'s 2D-3D
    inlier matches, COLMAP's pixels), as scene-world cameras keyed by synchronised frame."""
    corner = pixel_corner_intrinsics(K)
    anchors = {}
    for raw in registration["registered_frames"]:
        frame = int(raw) - start
        if not 0 <= frame < frames:
            continue
        here = registration["point_frame"] == raw
        ok, rvec, tvec = cv2.solvePnP(
            registration["points3D"][here].astype(float),
            registration["points2D"][here].astype(float),
            corner,
            None,
            flags=cv2.SOLVEPNP_ITERATIVE,
        )
        if ok:
            anchors[frame] = invert(rigid(cv2.Rodrigues(rvec)[0], tvec.ravel()))
    return anchors


def _camera_points(c2w: np.ndarray) -> np.ndarray:
    """(N * 4, 3) each camera's centre and a point AXIS_M along each of its axes."""
    centres = c2w[:, None, :3, 3]
    return (
        centres + np.concatenate([np.zeros((len(c2w), 1, 3)), AXIS_M * np.swapaxes(c2w[:, :3, :3], 1, 2)], 1)
    ).reshape(-1, 3)


def register_to_scene(
    c2w: np.ndarray, anchors: dict[int, np.ndarray], threshold_m: float, rng: np.random.Generator | None = None
) -> tuple[np.ndarray, dict]:
    """The rigid transform (4x4) taking metric cameras ``c2w`` onto the anchors, robust to wrong
    registrations (rigid: the metric scale stays eq. 6's); and a report with what a similarity's
    scale would have been (1: eq. 6 found the scene's scale)."""
    if len(anchors) < 3:
        raise ValueError(f"{len(anchors)} frames of the view registered into the scene (need 3)")
    frames = np.array(sorted(anchors))
    target = np.stack([anchors[f] for f in frames])
    source_points, target_points = _camera_points(c2w[frames]), _camera_points(target)
    fit, inliers = robust_procrustes(source_points, target_points, rng=rng, with_scale=False, absolute=threshold_m)
    similarity, _ = robust_procrustes(source_points[inliers], target_points[inliers], rng=rng, absolute=threshold_m)
    matrix = similarity_matrix(*fit)
    moved = transform_cameras(matrix, c2w[frames])
    residual = np.linalg.norm(moved[:, :3, 3] - target[:, :3, 3], axis=1)
    return matrix, {
        "anchors": len(frames),
        "inlier_anchors": int(inliers.reshape(-1, 4)[:, 0].sum()),
        "residual_median_m": float(np.median(residual)),
        "residual_max_m": float(residual.max()),
        "scale_to_scene": float(similarity[0]),
    }


def bodies_in_world(model: BodyModel, body: dict, matrix: np.ndarray) -> dict[str, np.ndarray]:
    """A body in the cameras' frame (``bodies_in_frame``) moved by a rigid ``matrix`` into the scene's world."""
    return move_body(matrix, body, pelvis_rest(model, body["betas"]), ("joints", "feet"))
