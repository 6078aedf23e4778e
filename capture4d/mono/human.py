"""The human part: SMPL per frame in the camera's frame, and the weak-perspective camera of eq. 5.

The built-in backend fits SMPL to one view's 2D keypoints, frame by frame (no temporal
term: as a per-frame network would), with the project's body model and joint-angle prior
and the mean shape. The body's metric size is the only depth cue, so the depth it finds is
the weak-perspective scale s = fx / z of eq. 5; both facings are tried (towards and away
from the camera) and the one that fits better kept.
"""

from __future__ import annotations

import numpy as np
import torch

from ..body.lbs import BodyModel
from ..body.skeleton import COCO_BODY_FROM_SMPL, JOINT_INDEX as J
from ..body.prior import geman_mcclure, limit_penalty, matrix_to_axis_angle
from ..logs import Progress

TORSO = (5, 6, 11, 12)  # COCO shoulders and hips
# SMPL's canonical body (Y up, facing +Z) standing upright in an upright OpenCV camera
# (y down), facing the camera (-z) or away from it (+z).
FACING = {"towards": np.diag([1.0, -1.0, -1.0]), "away": np.diag([-1.0, -1.0, 1.0])}


def pelvis_rest(model: BodyModel, betas: np.ndarray) -> np.ndarray:
    """(T, 3) or (3,) the pelvis of the shaped rest body: SMPL puts it at this + transl."""
    with torch.no_grad():
        return model.rest_joints(torch.as_tensor(betas, dtype=model.v_template.dtype))[..., 0, :].cpu().numpy()


def weak_perspective(transl: np.ndarray, pelvis: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Eq. 5's (s, tx, ty) per frame (T, 3) of a body at camera-frame translation ``transl`` (T, 3)."""
    centre = pelvis + transl
    s = K[0, 0] / centre[:, 2]
    return np.stack([s, s * transl[:, 0] + K[0, 2], s * transl[:, 1] * K[1, 1] / K[0, 0] + K[1, 2]], 1)


def camera_translation(cam: np.ndarray, pelvis: np.ndarray, K: np.ndarray) -> np.ndarray:
    """The camera-frame translation (T, 3) of a weak-perspective camera (T, 3): its inverse."""
    s = cam[:, 0]
    depth = K[0, 0] / s
    tx = (cam[:, 1] - K[0, 2]) / s
    ty = (cam[:, 2] - K[1, 2]) * K[0, 0] / (K[1, 1] * s)
    return np.stack([tx, ty, depth - pelvis[..., 2]], 1)


def _initial(model: BodyModel, keypoints: np.ndarray, K: np.ndarray, facing: str) -> dict[str, torch.Tensor]:
    """Upright, facing one way, arms down, at the depth where the rest torso spans the detected one."""
    dtype = model.v_template.dtype
    rest = model.rest_joints(torch.zeros(model.shapedirs.shape[-1], dtype=dtype)).numpy()
    rest_torso = np.linalg.norm(
        0.5 * (rest[J["left_shoulder"]] + rest[J["right_shoulder"]])
        - 0.5 * (rest[J["left_hip"]] + rest[J["right_hip"]])
    )
    px = keypoints[..., :2]
    torso_px = np.linalg.norm(0.5 * (px[:, 5] + px[:, 6]) - 0.5 * (px[:, 11] + px[:, 12]), axis=1)
    depth = K[0, 0] * rest_torso / np.maximum(torso_px, 1.0)
    hips = 0.5 * (px[:, 11] + px[:, 12])
    centre = np.stack([(hips[:, 0] - K[0, 2]) / K[0, 0] * depth, (hips[:, 1] - K[1, 2]) / K[1, 1] * depth, depth], 1)
    frames = len(keypoints)
    body_pose = np.zeros((frames, 23, 3))
    for side, sign in (("left", 1), ("right", -1)):
        body_pose[:, J[f"{side}_shoulder"] - 1, 2] = -sign * 1.2
    rot = torch.as_tensor(np.tile(FACING[facing], (frames, 1, 1)), dtype=dtype)
    as_t = lambda a: torch.as_tensor(a, dtype=dtype)  # noqa: E731
    return {"global_orient": matrix_to_axis_angle(rot), "body_pose": as_t(body_pose), "transl": as_t(centre - rest[0])}


def _keypoints(model: BodyModel, params: dict, vertex_ids: torch.Tensor, betas: torch.Tensor) -> torch.Tensor:
    out = model(params["global_orient"], params["body_pose"], betas, params["transl"], vertex_ids=vertex_ids)
    face, feet = out["vertices"][:, :5], out["vertices"][:, 5:]
    return torch.cat([face, out["joints"][:, list(COCO_BODY_FROM_SMPL)], feet], 1)


def _frame_losses(
    model: BodyModel,
    params: dict,
    observed: torch.Tensor,
    K: torch.Tensor,
    scale_px: float,
    prior: float,
    joints: tuple | slice = slice(None),
) -> torch.Tensor:
    """(T,) per-frame loss: confidence-weighted robust reprojection (px^2) plus the pose prior."""
    ids = torch.cat([model.coco_face_vertices, model.foot_keypoint_vertices])
    betas = torch.zeros(model.shapedirs.shape[-1], dtype=observed.dtype)
    points = _keypoints(model, params, ids, betas)[:, joints]
    pix = points @ K.T
    pix = pix[..., :2] / pix[..., 2:3].clamp(min=1e-3)
    conf = observed[:, joints, 2]
    err2 = ((pix - observed[:, joints, :2]) ** 2).sum(-1)
    loss = (conf * geman_mcclure(err2, scale_px)).sum(1) / conf.sum(1).clamp(min=1e-6)
    if not prior:
        return loss
    pose = params["body_pose"]  # the limits' mean over frames on every frame: summed, it is their sum
    return loss + prior * limit_penalty(pose) + 0.01 * prior * (pose**2).sum((1, 2))


def _minimise(names: list[str], params: dict, losses, iterations: int, what: str) -> None:
    variables = [params[n].requires_grad_(True) for n in names]
    optimizer = torch.optim.LBFGS(
        variables, lr=1.0, max_iter=iterations, history_size=30, line_search_fn="strong_wolfe", tolerance_change=1e-10
    )

    def closure():
        optimizer.zero_grad()
        loss = losses().sum()
        loss.backward()
        return loss

    progress = Progress(what, iterations)
    optimizer.step(closure)
    progress.done(iterations, loss=float(closure().detach()))
    for v in variables:
        v.requires_grad_(False)


def fit_single_view(
    model: BodyModel,
    keypoints: np.ndarray,
    K: np.ndarray,
    min_conf: float,
    iterations: tuple[int, int],
    prior: float,
) -> dict[str, np.ndarray]:
    """SMPL per frame (mean shape) in the camera's frame from keypoints (T, 23, 3) of one view,
    with eq. 5's weak-perspective camera. A frame whose torso was not detected is not valid
    and holds the nearest valid frame's body."""
    dtype = model.v_template.dtype
    obs = np.where(keypoints[..., 2:3] >= min_conf, keypoints, 0.0)
    valid = (obs[:, TORSO, 2] > 0).all(1)
    if not valid.any():
        raise ValueError("no frame has the torso (shoulders and hips) detected: nothing to fit")
    observed = torch.as_tensor(obs[valid], dtype=dtype)
    Kt = torch.as_tensor(K, dtype=dtype)
    candidates = []
    for facing in FACING:  # stage 1: orientation and position on the torso, each facing
        params = _initial(model, obs[valid], K, facing)
        _minimise(
            ["global_orient", "transl"],
            params,
            lambda p=params: _frame_losses(model, p, observed, Kt, 50.0, 0.0, TORSO),
            iterations[0],
            f"single-view fit, facing {facing}",
        )
        with torch.no_grad():
            candidates.append((params, _frame_losses(model, params, observed, Kt, 50.0, 0.0)))
    pick = (candidates[1][1] < candidates[0][1])[:, None]
    params = {
        k: torch.where(pick.reshape(-1, *[1] * (v.dim() - 1)), candidates[1][0][k], v)
        for k, v in candidates[0][0].items()
    }
    _minimise(
        list(params),
        params,
        lambda: _frame_losses(model, params, observed, Kt, 10.0, prior),
        iterations[1],
        "single-view fit, all",
    )
    fitted = np.flatnonzero(valid)  # each frame's row: its own, else the nearest fitted frame's
    rows = np.round(np.interp(np.arange(len(obs)), fitted, np.arange(len(fitted)))).astype(int)
    out = {k: v.detach().numpy()[rows] for k, v in params.items()}
    betas = np.zeros(model.shapedirs.shape[-1])
    residual = np.full(len(obs), np.nan)
    with torch.no_grad():  # a wide kernel: about the confidence-weighted RMS error
        residual[valid] = _frame_losses(model, params, observed, Kt, 1e6, 0.0).sqrt().numpy()
    return {
        "global_orient": out["global_orient"],
        "body_pose": out["body_pose"],
        "betas": betas,
        "cam": weak_perspective(out["transl"], pelvis_rest(model, betas), K),
        "K": np.asarray(K, float),
        "valid": valid,
        "frame_ids": np.arange(len(obs)),
        "facing_away": pick[:, 0].numpy()[rows],
        "reprojection_px": residual,
    }
