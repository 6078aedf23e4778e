"""The SMPL fit over a whole sequence, in stages, in PyTorch (CPU, or CUDA when present).

Initialisation from the triangulated keypoints: the pelvis from the hips, the heading
from the hips and shoulders. Stage (a) fits global orientation and translation to the
torso keypoints. Stage (b) fits everything (its tight pass all but the shape): 3D
keypoints, each view's 2D keypoints (reprojection), joint velocity and acceleration, a
pose prior (joint-angle limits, or a GMM the user supplies), one shape for the
sequence, and scene terms from the height map: no vertex of either foot below the
surface (the foot keypoints are noisy, and a detector may give none: this keeps a sole
flat on the floor and the toes of a rolling foot out of a step), and feet still while
in contact, where contact is found from the 3D keypoints alone (``stance``), not from
the fit.

Each stage runs L-BFGS in rounds of ``ROUND`` iterations and stops once a round lowers the
loss by less than ``tolerance`` of it (or at its iteration budget). The body model skins
only the vertices the terms read: the face keypoints, the foot keypoints and each foot's
convex hull. Progress goes to the log (``capture4d.logs.Progress``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..body.lbs import BodyModel
from ..body.soles import foot_vertex_sets
from ..body.skeleton import COCO_BODY_FROM_SMPL, FOOT_CONTACT_FROM_KEYPOINTS, JOINT_INDEX as J, canonical_to_world
from ..logs import Progress
from .stance import foot_contact, ground_for_feet

TORSO = (5, 6, 11, 12)  # COCO shoulders and hips
ROUND = 25  # L-BFGS iterations between convergence checks (and progress lines)
TOE_FLEX = (-0.35, 0.0, 0.35)  # the toes' joint-angle limits (below) and straight: the feet's hulls
OVERHANG_M = 0.1  # deeper below the height map than this, a foot is under something, not in it
# Joint-angle limits (radians) on each axis-angle component of the 23 body joints,
# the built-in pose prior: knees bend one way (+x), elbows one way each (about y). Ankles
# flex (x) but hardly twist (y) or roll (z), toes flex a little: the foot keypoints are
# noisy (a small toe 2 cm off rolls the foot 10 degrees), a rounded sole rolls without
# the height-map term noticing, and a simulator's box foot then digs an edge into the floor.
_LIMITS = np.tile(np.array([[-1.6, 1.6], [-1.0, 1.0], [-1.0, 1.0]]), (23, 1, 1))
for side, sign in (("left", 1), ("right", -1)):
    _LIMITS[J[f"{side}_knee"] - 1] = [[-0.05, 2.6], [-0.15, 0.15], [-0.15, 0.15]]
    _LIMITS[J[f"{side}_elbow"] - 1] = [[-0.4, 0.4], sorted([-2.6 * sign, 0.1 * sign]), [-0.6, 0.6]]
    _LIMITS[J[f"{side}_ankle"] - 1] = [[-1.6, 0.8], [-0.1, 0.1], [-0.1, 0.1]]
    _LIMITS[J[f"{side}_foot"] - 1] = [[-0.35, 0.35], [-0.1, 0.1], [-0.1, 0.1]]
    _LIMITS[J[f"{side}_shoulder"] - 1] = [[-1.6, 1.6], [-1.6, 1.6], [-1.8, 1.8]]


@dataclass
class FitWeights:
    keypoints3d: float = 1.0
    reprojection: float = 0.05
    velocity: float = 0.0
    acceleration: float = 30.0
    pose_prior: float = 10.0
    pose_l2: float = 0.01
    shape: float = 0.1
    feet_above_ground: float = 100.0
    feet_still: float = 10.0


def matrix_to_axis_angle(rot: torch.Tensor) -> torch.Tensor:
    from scipy.spatial.transform import Rotation

    return torch.as_tensor(Rotation.from_matrix(rot.detach().cpu().numpy()).as_rotvec(), dtype=rot.dtype,
                           device=rot.device)


def initial_guess(model: BodyModel, keypoints3d: torch.Tensor) -> dict[str, torch.Tensor]:
    """Heading from hips and shoulders, pelvis from the hips, rest pose, mean shape."""
    left = (keypoints3d[:, 11] - keypoints3d[:, 12]) + (keypoints3d[:, 5] - keypoints3d[:, 6])
    up = torch.tensor([0.0, 0.0, 1.0], dtype=keypoints3d.dtype, device=keypoints3d.device)
    forward = torch.linalg.cross(left, up.expand_as(left))
    yaw = torch.atan2(forward[:, 1], forward[:, 0])
    rot = torch.as_tensor(canonical_to_world(yaw.cpu().numpy()), dtype=keypoints3d.dtype, device=keypoints3d.device)
    betas = torch.zeros(10, dtype=keypoints3d.dtype, device=keypoints3d.device)
    rest = model.rest_joints(betas)
    hip_mid = 0.5 * (rest[J["left_hip"]] + rest[J["right_hip"]])
    pelvis = 0.5 * (keypoints3d[:, 11] + keypoints3d[:, 12]) + (rot @ (rest[0] - hip_mid))
    frames = len(keypoints3d)
    body_pose = torch.zeros_like(keypoints3d[:, :1]).expand(frames, 23, 3).clone()
    for side, sign in (("left", 1), ("right", -1)):  # arms down at the sides, not SMPL's T-pose
        body_pose[:, J[f"{side}_shoulder"] - 1, 2] = -sign * 1.2
    return {"global_orient": matrix_to_axis_angle(rot), "body_pose": body_pose, "betas": betas,
            "transl": pelvis - rest[0]}


def _robust(sq: torch.Tensor, scale: float) -> torch.Tensor:
    """Geman-McClure on squared residuals, in the residual's units squared."""
    return scale**2 * sq / (sq + scale**2)


def height_lookup(heightmap: dict, xy: torch.Tensor) -> torch.Tensor:
    """Surface height under points (..., 2), bilinear. Cells with no surface read as the floor."""
    height = torch.as_tensor(np.where(np.isfinite(heightmap["height"]), heightmap["height"], heightmap["floor_z"]),
                             dtype=xy.dtype, device=xy.device)
    x0, y0, cell = float(heightmap["x"][0]), float(heightmap["y"][0]), float(heightmap["cell_m"])
    gx = ((xy[..., 0] - x0) / cell).clamp(0, height.shape[1] - 1.001)
    gy = ((xy[..., 1] - y0) / cell).clamp(0, height.shape[0] - 1.001)
    ix, iy = gx.floor().long(), gy.floor().long()
    fx, fy = gx - ix, gy - iy
    h00, h01 = height[iy, ix], height[iy, ix + 1]
    h10, h11 = height[iy + 1, ix], height[iy + 1, ix + 1]
    return (1 - fy) * ((1 - fx) * h00 + fx * h01) + fy * ((1 - fx) * h10 + fx * h11)


def _limit_penalty(body_pose: torch.Tensor) -> torch.Tensor:
    limits = torch.as_tensor(_LIMITS, dtype=body_pose.dtype, device=body_pose.device)
    below = torch.relu(limits[..., 0] - body_pose)
    above = torch.relu(body_pose - limits[..., 1])
    return (below**2 + above**2).sum(-1).sum(-1).mean()


class GMMPrior:
    """SMPLify's pose prior: a Gaussian mixture over the 69 body-pose values (max-mixture)."""

    def __init__(self, means: np.ndarray, covars: np.ndarray, weights: np.ndarray, dtype=torch.float64):
        self.means = torch.as_tensor(means, dtype=dtype)
        precisions = np.linalg.inv(covars)
        self.precisions = torch.as_tensor(precisions, dtype=dtype)
        logdet = np.linalg.slogdet(covars)[1]
        self.constants = torch.as_tensor(-np.log(weights) + 0.5 * logdet, dtype=dtype)

    def to(self, device, dtype) -> "GMMPrior":
        """This prior on ``device`` in ``dtype`` (the fit's)."""
        prior = object.__new__(GMMPrior)
        for name in ("means", "precisions", "constants"):
            setattr(prior, name, getattr(self, name).to(device=device, dtype=dtype))
        return prior

    def __call__(self, body_pose: torch.Tensor) -> torch.Tensor:
        diff = body_pose.reshape(len(body_pose), 1, -1) - self.means[None]
        mahalanobis = torch.einsum("tki,kij,tkj->tk", diff, self.precisions, diff)
        return (0.5 * mahalanobis + self.constants).min(dim=1).values.mean()


def keypoint_weights(valid: np.ndarray) -> np.ndarray:
    """(T, J) weight of each 3D keypoint: 1 where triangulated, half where only the refinement
    filled it in, 0 for a keypoint never triangulated (a detector without feet, say)."""
    return np.where(valid, 1.0, 0.5) * valid.any(0)


def foot_hull_vertices(model: BodyModel) -> np.ndarray:
    """Vertex ids of each foot's convex hull, with the toes straight and flexed to their limits:
    the only vertices of a foot that can be its lowest over a plane (on the stand-in 89 of 267
    per foot), so the term keeping the feet above the ground needs no others."""
    from scipy.spatial import ConvexHull

    body_pose = np.zeros((len(TOE_FLEX), 23, 3))
    for side in ("left", "right"):
        body_pose[:, J[f"{side}_foot"] - 1, 0] = TOE_FLEX
    rest = {"global_orient": np.zeros((len(TOE_FLEX), 3)), "body_pose": body_pose,
            "betas": np.zeros(model.shapedirs.shape[-1]), "transl": np.zeros((len(TOE_FLEX), 3))}
    vertices = model.pose(rest)["vertices"]
    hulls = [ids[ConvexHull(posed[ids]).vertices] for ids in foot_vertex_sets(model.weights.cpu().numpy())
             for posed in vertices]
    return np.unique(np.concatenate(hulls))


def _minimise(optimizer, closure, iterations: int, tolerance: float, progress: Progress) -> tuple[list[float], int]:
    """L-BFGS in rounds of ROUND iterations until a round gains less than ``tolerance`` of the
    loss, or ``iterations`` are spent. Returns the loss before and after, and the iterations run."""
    done, history = 0, [float(closure().detach())]
    while done < iterations:
        rounds = min(ROUND, iterations - done)
        optimizer.param_groups[0].update(max_iter=rounds, max_eval=rounds * 5 // 4)
        optimizer.step(closure)
        done += rounds
        loss = float(closure().detach())
        progress(done, loss=loss)
        gained, history = history[-1] - loss, history + [loss]
        if gained <= tolerance * abs(history[-2]):
            break
    progress.done(done, loss=history[-1])
    return [history[0], history[-1]], done


def fit(model: BodyModel, keypoints3d: np.ndarray, weights3d: np.ndarray, keypoints2d: np.ndarray,
        projections: np.ndarray, heightmap: dict, fps: float, fit_weights: FitWeights = FitWeights(),
        gmm: GMMPrior | None = None, iterations: tuple[int, int] = (60, 1000), device: str = "cpu",
        tolerance: float = 1e-3, contact: np.ndarray | None = None, dtype: torch.dtype | None = None) -> dict:
    """Fit the sequence. keypoints3d (T,23,3), weights3d (T,23), keypoints2d (V,T,23,3), projections (V,T,3,4),
    keypoints in the KEYPOINTS layout (a weight of 0 ignores a keypoint). ``contact`` (T,4) bool holds the
    feet still (left heel, left toe, right heel, right toe); by default found from the keypoints
    (``stance.foot_contact`` with its default settings). ``dtype``: float64 on the CPU, float32 on CUDA
    unless given."""
    dtype = dtype or (torch.float64 if device == "cpu" else torch.float32)
    model = model.to(device=device, dtype=dtype)
    gmm = gmm.to(device, dtype) if gmm is not None else None
    X = torch.as_tensor(keypoints3d, dtype=dtype, device=device)
    w3 = torch.as_tensor(weights3d, dtype=dtype, device=device)
    kp2 = torch.as_tensor(keypoints2d, dtype=dtype, device=device)
    P = torch.as_tensor(projections, dtype=dtype, device=device)
    params = {k: v.clone().requires_grad_(True) for k, v in initial_guess(model, X).items()}
    ground = ground_for_feet(heightmap)
    if contact is None:
        contact = foot_contact(keypoints3d, fps, heightmap, np.asarray(weights3d) > 0)
    contact = torch.as_tensor(contact, dtype=torch.bool, device=device)
    face_ids, toe_heel_ids = model.coco_face_vertices, model.foot_keypoint_vertices
    sole_ids = torch.as_tensor(foot_hull_vertices(model), device=device)
    vertex_ids = torch.cat([face_ids, toe_heel_ids, sole_ids])
    toes_at = slice(len(face_ids), len(face_ids) + len(toe_heel_ids))
    fw = fit_weights
    # Stage (b) runs twice: first with a wide robust kernel (all of the body pulls), then
    # with a tight one (outlying keypoints stop pulling); reprojection scales along (px).
    stages = (("stage_a", iterations[0], 1.0), ("stage_b_wide", iterations[1] // 2, 0.5),
              ("stage_b", iterations[1], 0.05))
    history: dict[str, list[float]] = {}
    used: dict[str, int] = {}

    def evaluate(full: bool):
        out = model(params["global_orient"], params["body_pose"] if full else params["body_pose"].detach(),
                    params["betas"] if full else params["betas"].detach(), params["transl"], vertex_ids=vertex_ids)
        vertices = out["vertices"]
        face, toes_heels, soles = vertices[:, :toes_at.start], vertices[:, toes_at], vertices[:, toes_at.stop:]
        keypoints = torch.cat([face, out["joints"][:, list(COCO_BODY_FROM_SMPL)], toes_heels], 1)
        return keypoints, toes_heels[:, list(FOOT_CONTACT_FROM_KEYPOINTS)], soles, out["joints"]

    def closure_for(stage: str, optimizer, scale_m: float):
        def closure():
            optimizer.zero_grad()
            keypoints, feet, soles, joints = evaluate(stage != "stage_a")
            if stage == "stage_a":
                sq = ((keypoints[:, TORSO] - X[:, TORSO]) ** 2).sum(-1)
                loss = (w3[:, TORSO] * sq).sum() / w3[:, TORSO].sum().clamp(min=1e-6)
            else:
                loss = sum(_terms(keypoints, feet, soles, joints, scale_m).values())
            loss.backward()
            return loss
        return closure

    def _terms(keypoints, feet, soles, joints, scale_m):
        sq = ((keypoints - X) ** 2).sum(-1)
        terms = {"keypoints3d": fw.keypoints3d * (w3 * _robust(sq, scale_m)).sum() / w3.sum().clamp(min=1e-6) * 1e4}
        homo = torch.cat([keypoints, torch.ones_like(keypoints[..., :1])], -1)
        pix = (P[:, :, None] * homo[None, :, :, None]).sum(-1)  # (V, T, J, 3), as a sum: no batched 3 x 4 matmuls
        pix = pix[..., :2] / pix[..., 2:3].clamp(min=1e-3)
        conf = kp2[..., 2]
        err2 = ((pix - kp2[..., :2]) ** 2).sum(-1)
        terms["reprojection"] = fw.reprojection * (conf * _robust(err2, scale_m * 200)).sum() / conf.sum().clamp(min=1e-6)
        if len(joints) > 2:
            terms["velocity"] = fw.velocity * ((joints[1:] - joints[:-1]) ** 2).sum(-1).mean() * 1e2
            terms["acceleration"] = fw.acceleration * ((joints[2:] - 2 * joints[1:-1] + joints[:-2]) ** 2).sum(-1).mean() * 1e2
        terms["pose_prior"] = fw.pose_prior * (gmm(params["body_pose"]) if gmm is not None
                                               else _limit_penalty(params["body_pose"]))
        terms["pose_l2"] = fw.pose_l2 * (params["body_pose"] ** 2).sum(-1).sum(-1).mean()
        terms["shape"] = fw.shape * (params["betas"] ** 2).sum()
        # Scene terms only once the body is in place (the tight stage): they are stiff.
        # A height map is 2.5-D: a foot far below the surface is under an overhang (a seat),
        # not inside it, so only shallow penetration counts. Summed over a foot's hull
        # vertices: a whole sole a centimetre down costs as much as a keypoint a few
        # centimetres off.
        if scale_m < 0.1:
            depth = height_lookup(ground, soles[..., :2]) - soles[..., 2]
            shallow = (depth < OVERHANG_M).to(depth.dtype)
            terms["feet_above_ground"] = fw.feet_above_ground * (shallow * torch.relu(depth) ** 2).sum(-1).mean() * 1e2
            if len(feet) > 1:
                both = contact[1:] & contact[:-1]
                step = ((feet[1:] - feet[:-1]) ** 2).sum(-1)
                terms["feet_still"] = fw.feet_still * (step * both).sum() / both.sum().clamp(min=1) * 1e4
        return terms

    for stage, n_iter, scale_m in stages:
        names = ["global_orient", "transl"] if stage == "stage_a" else list(params)
        if stage == "stage_b":
            # The shape stays as the wide stage left it: shared by every frame, it would
            # otherwise take up the scene terms, shortening the legs to lift all feet out of
            # the floor at once (on the demo by 2 cm, the ankles 2 cm above their keypoints).
            names.remove("betas")
        optimizer = torch.optim.LBFGS([params[n] for n in names], lr=1.0, history_size=50,
                                      line_search_fn="strong_wolfe", tolerance_change=1e-12, tolerance_grad=1e-10)
        progress = Progress(f"fit {stage}", n_iter)
        history[stage], used[stage] = _minimise(optimizer, closure_for(stage, optimizer, scale_m), n_iter, tolerance, progress)
    with torch.no_grad():
        keypoints, feet, soles, joints = evaluate(True)
        final_terms = {k: float(v) for k, v in _terms(keypoints, feet, soles, joints, stages[-1][2]).items()}
    return {**{k: v.detach().cpu().numpy() for k, v in params.items()},
            "joints": joints.cpu().numpy(), "keypoints": keypoints.cpu().numpy(), "feet": feet.cpu().numpy(),
            "contact": contact.cpu().numpy(), "history": history, "iterations": used, "terms": final_terms}
