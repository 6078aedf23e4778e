"""Two-view triangulation of keypoints (COCO-17 and the feet), with left/right-swap repair, a
reprojection gate and a refinement over the whole sequence.

1. Per frame, each view's keypoints are tried as given and with left and right
   exchanged; the assignment with the lower reprojection error wins (detectors swap
   sides now and then, and a swap in one view is a large, consistent error).
2. Confidence-weighted DLT per joint and frame (release thresholds: each view's
   confidence at least 0.6 and their product at least 0.36), vectorised.
3. A joint whose reprojection error in any view exceeds the gate is dropped.
4. Refinement of all 3D keypoints together: confidence-weighted robust reprojection,
   bone-length constancy and temporal smoothness; dropped joints are filled from
   their neighbours in time through the smoothness term. A keypoint never triangulated
   in the whole sequence (a detector without feet) has no bones and stays as filled.
"""
from __future__ import annotations

import warnings

import numpy as np
import torch

from ..body.skeleton import KEYPOINT_FLIP
from ..geometry import invert

# Bones whose length stays constant over a sequence (KEYPOINTS indices); each foot: ankle to
# heel and big toe, heel to big toe, big to small toe.
BONES = ((5, 7), (7, 9), (6, 8), (8, 10), (11, 13), (13, 15), (12, 14), (14, 16), (5, 6), (11, 12),
         (5, 11), (6, 12), (1, 3), (2, 4), (0, 1), (0, 2),
         (15, 19), (15, 17), (19, 17), (17, 18), (16, 22), (16, 20), (22, 20), (20, 21))


def projection_matrices(K: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """(T, 3, 4) projection matrices K [R | t] from camera-to-world poses."""
    w2c = invert(c2w)
    return np.einsum("ij,tjk->tik", K, w2c[:, :3, :])


def project_points(P: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(T, J, 2) pixels of (T, J, 3) points through (T, 3, 4) projections."""
    homo = np.concatenate([points, np.ones(points.shape[:-1] + (1,))], -1)
    pix = np.einsum("tik,tjk->tji", P, homo)
    with np.errstate(divide="ignore", invalid="ignore"):
        return pix[..., :2] / pix[..., 2:3]


def dlt(P: np.ndarray, keypoints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted DLT. P (V, T, 3, 4), keypoints (V, T, J, 2), weights (V, T, J) -> (T, J, 3)."""
    rows_x = keypoints[..., 0:1] * P[:, :, None, 2] - P[:, :, None, 0]  # (V, T, J, 4)
    rows_y = keypoints[..., 1:2] * P[:, :, None, 2] - P[:, :, None, 1]
    w = weights[..., None]
    A = np.concatenate([w * rows_x, w * rows_y], axis=0)  # (2V, T, J, 4)
    A = np.moveaxis(A, 0, 2)  # (T, J, 2V, 4)
    _, _, vt = np.linalg.svd(A)
    X = vt[..., -1, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        return X[..., :3] / X[..., 3:4]


def _errors(P, keypoints, points):
    return np.stack([np.linalg.norm(project_points(P[v], points) - keypoints[v, ..., :2], axis=-1)
                     for v in range(len(P))])


def triangulate(keypoints: np.ndarray, P: np.ndarray, min_conf: float = 0.6, min_product: float = 0.36,
                gate_px: float = 20.0) -> dict[str, np.ndarray]:
    """keypoints (V, T, J, 3) with confidences, P (V, T, 3, 4) -> joints, confidence, residuals, swaps."""
    views = len(keypoints)
    keypoints = keypoints.copy()
    # 1. Left/right repair: for each view but the first, keep whichever side assignment agrees better.
    swapped = np.zeros(keypoints.shape[:2], bool)
    for v in range(1, views):
        trial = {}
        for flip in (False, True):
            kp = keypoints.copy()
            if flip:
                kp[v] = kp[v][:, list(KEYPOINT_FLIP)]
            weights = np.where(kp[..., 2] >= min_conf, kp[..., 2], 0.0)
            points = dlt(P, kp[..., :2], weights)
            err = _errors(P, kp, np.nan_to_num(points))
            usable = (weights > 0).all(0)
            trial[flip] = np.where(usable, err.max(0), 0).sum(1) / np.maximum(usable.sum(1), 1)
        flip_better = trial[True] < 0.5 * trial[False]
        keypoints[v, flip_better] = keypoints[v, flip_better][:, list(KEYPOINT_FLIP)]
        swapped[v] = flip_better
    # A frame where every view was swapped triangulates mirrored: compare with its neighbours.
    conf = keypoints[..., 2]
    weights = np.where(conf >= min_conf, conf, 0.0)
    points = dlt(P, keypoints[..., :2], weights)
    mirrored = _mirrored_frames(points, (weights > 0).all(0))
    keypoints[:, mirrored] = keypoints[:, mirrored][:, :, list(KEYPOINT_FLIP)]
    swapped[:, mirrored] = ~swapped[:, mirrored]
    conf = keypoints[..., 2]
    weights = np.where(conf >= min_conf, conf, 0.0)
    usable = ((weights > 0).sum(0) >= 2) & (np.prod(np.where(weights > 0, conf, 1.0), axis=0) >= min_product)
    points = dlt(P, keypoints[..., :2], weights)
    residual = _errors(P, keypoints, np.nan_to_num(points))
    valid = usable & np.all(np.where(weights > 0, residual, 0) < gate_px, axis=0) & np.all(np.isfinite(points), -1)
    # Where the thresholds reject a joint but every view saw it, a DLT over all detections
    # is a better starting point for the refinement than interpolation in time.
    seen = (conf > 0).all(0) & ~valid
    loose = dlt(P, keypoints[..., :2], conf)
    loose_residual = _errors(P, keypoints, np.nan_to_num(loose))
    start = np.where(valid[..., None], points, np.nan)
    fallback = seen & np.all(loose_residual < 2 * gate_px, axis=0) & np.all(np.isfinite(loose), -1)
    start[fallback] = loose[fallback]
    return {"joints": points, "valid": valid, "start": start, "residual_px": residual, "swapped": swapped,
            "keypoints": keypoints, "weights": weights}


def _mirrored_frames(points: np.ndarray, usable: np.ndarray, half_window: int = 7) -> np.ndarray:
    """Frames whose left/right labelling disagrees with the median of their neighbours."""
    pts = np.where(usable[..., None], points, np.nan)
    mirrored = np.zeros(len(points), bool)
    for t in range(len(points)):
        lo, hi = max(0, t - half_window), min(len(points), t + half_window + 1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN joints are expected
            reference = np.nanmedian(pts[lo:hi], axis=0)
            direct = np.nanmean(np.linalg.norm(pts[t] - reference, axis=-1))
            flipped = np.nanmean(np.linalg.norm(pts[t][list(KEYPOINT_FLIP)] - reference, axis=-1))
        mirrored[t] = flipped < 0.5 * direct
    return mirrored


def refine(start: np.ndarray, keypoints: np.ndarray, P: np.ndarray,
           bone_weight: float = 100.0, smooth_weight: float = 10000.0, robust_px: float = 10.0,
           iterations: int = 200) -> np.ndarray:
    """Refine all 3D keypoints (T, J, 3) jointly; joints with no start (NaN) are interpolated first.

    Every detection counts here, weighted by its confidence squared (low-confidence
    ones too: hidden joints are noisier, not useless); the robust (Cauchy) loss and the
    bone and smoothness terms keep a wrong detection from pulling a joint away.
    """
    valid = np.all(np.isfinite(start), -1)
    x = torch.tensor(_fill_invalid(start, valid), dtype=torch.float64, requires_grad=True)
    P_t = torch.as_tensor(P, dtype=torch.float64)
    kp = torch.as_tensor(keypoints[..., :2], dtype=torch.float64)
    w = torch.as_tensor(keypoints[..., 2], dtype=torch.float64) ** 2
    seen = valid.any(0)
    bones = torch.tensor([bone for bone in BONES if seen[list(bone)].all()], dtype=torch.long).reshape(-1, 2)
    with torch.no_grad():
        lengths = torch.linalg.norm(x[:, bones[:, 0]] - x[:, bones[:, 1]], dim=-1)
        mask = torch.as_tensor(valid[:, bones.numpy()].all(-1))
        target = torch.tensor([lengths[mask[:, b], b].median() if mask[:, b].any() else lengths[:, b].median()
                               for b in range(len(bones))], dtype=torch.float64)
    optimizer = torch.optim.LBFGS([x], lr=1.0, max_iter=iterations, line_search_fn="strong_wolfe")

    def closure():
        optimizer.zero_grad()
        homo = torch.cat([x, torch.ones_like(x[..., :1])], -1)
        pix = torch.einsum("vtik,tjk->vtji", P_t, homo)
        pix = pix[..., :2] / pix[..., 2:3].clamp(min=1e-3)
        err2 = ((pix - kp) ** 2).sum(-1)
        reproj = (w * robust_px**2 * torch.log1p(err2 / robust_px**2)).sum() / w.sum().clamp(min=1)
        length = torch.linalg.norm(x[:, bones[:, 0]] - x[:, bones[:, 1]], dim=-1)
        bone = ((length - target) ** 2).mean() if len(bones) else 0.0
        smooth = ((x[2:] - 2 * x[1:-1] + x[:-2]) ** 2).sum(-1).mean() if len(x) > 2 else x.sum() * 0
        loss = reproj + bone_weight * bone + smooth_weight * smooth
        loss.backward()
        return loss

    optimizer.step(closure)
    return x.detach().numpy()


def _fill_invalid(points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Linear interpolation over time of invalid joints (held at the ends)."""
    out = np.array(points, float)
    t = np.arange(len(points))
    for j in range(points.shape[1]):
        good = valid[:, j]
        if not good.any():
            out[:, j] = np.nanmedian(points[valid], axis=0) if valid.any() else 0.0
            continue
        for k in range(3):
            out[:, j, k] = np.interp(t, t[good], points[good, j, k])
    return out
