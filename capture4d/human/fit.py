"""The SMPL fit over a whole sequence, in stages, in PyTorch (CPU, or CUDA when present).

Initialisation from the triangulated keypoints: the pelvis from the hips, the heading
from the hips and shoulders. Stage (a) fits global orientation and translation to the
torso keypoints. Stage (b) fits everything (its tight pass all but the shape): 3D
keypoints, each view's 2D keypoints (reprojection), joint velocity and acceleration, a
pose prior (joint-angle limits, or a GMM the user supplies), one shape for the
sequence, and scene terms from the height map: no vertex of either foot below the
surface (the foot keypoints are noisy, and a detector may give none: this keeps a sole
flat on the floor and the toes of a rolling foot out of a step), and feet still while
in contact.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..body.lbs import BodyModel
from ..body.soles import foot_vertex_sets
from ..body.skeleton import COCO_BODY_FROM_SMPL, FOOT_CONTACT_FROM_KEYPOINTS, JOINT_INDEX as J, canonical_to_world

TORSO = (5, 6, 11, 12)  # COCO shoulders and hips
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


def ground_for_feet(heightmap: dict) -> dict:
    """The height map with each cell the lowest of its 3 x 3 neighbourhood, cells with no
    surface reading as the floor. Interpolated, it never raises a step's edge under a foot
    beside the step (as interpolating the map itself does, half a cell out), and unlike the
    lowest of the four surrounding cells it is continuous: the fit's line search stalled
    on that one's jumps (on one demo input after 24 of 1000 iterations, feet sliding 6 mm)."""
    from scipy.ndimage import minimum_filter

    height = np.where(np.isfinite(heightmap["height"]), heightmap["height"], heightmap["floor_z"])
    return {**heightmap, "height": minimum_filter(height, size=3, mode="nearest")}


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

    def __call__(self, body_pose: torch.Tensor) -> torch.Tensor:
        diff = body_pose.reshape(len(body_pose), 1, -1) - self.means[None]
        mahalanobis = torch.einsum("tki,kij,tkj->tk", diff, self.precisions, diff)
        return (0.5 * mahalanobis + self.constants).min(dim=1).values.mean()


def contact_frames(points: np.ndarray, surface: np.ndarray, fps: float, height_m: float = 0.08,
                   speed_m_s: float = 0.4) -> np.ndarray:
    """(T, P) bool: a foot point low over the surface and slow is in contact.
    Speed is taken from positions smoothed over a few frames (they are noisy)."""
    from scipy.ndimage import gaussian_filter1d

    smooth = gaussian_filter1d(points, 2.0, axis=0, mode="nearest")
    speed = np.zeros(points.shape[:2])
    speed[1:] = np.linalg.norm(np.diff(smooth, axis=0), axis=-1) * fps
    if len(speed) > 1:
        speed[0] = speed[1]
    return (smooth[..., 2] - surface < height_m) & (speed < speed_m_s)


def keypoint_weights(valid: np.ndarray) -> np.ndarray:
    """(T, J) weight of each 3D keypoint: 1 where triangulated, half where only the refinement
    filled it in, 0 for a keypoint never triangulated (a detector without feet, say)."""
    return np.where(valid, 1.0, 0.5) * valid.any(0)


def fit(model: BodyModel, keypoints3d: np.ndarray, weights3d: np.ndarray, keypoints2d: np.ndarray,
        projections: np.ndarray, heightmap: dict, fps: float, fit_weights: FitWeights = FitWeights(),
        gmm: GMMPrior | None = None, iterations: tuple[int, int] = (60, 1000), device: str = "cpu") -> dict:
    """Fit the sequence. keypoints3d (T,23,3), weights3d (T,23), keypoints2d (V,T,23,3), projections (V,T,3,4),
    keypoints in the KEYPOINTS layout (a weight of 0 ignores a keypoint)."""
    dtype = torch.float64 if device == "cpu" else torch.float32
    model = model.to(device=device, dtype=dtype)
    X = torch.as_tensor(keypoints3d, dtype=dtype, device=device)
    w3 = torch.as_tensor(weights3d, dtype=dtype, device=device)
    kp2 = torch.as_tensor(keypoints2d, dtype=dtype, device=device)
    P = torch.as_tensor(projections, dtype=dtype, device=device)
    params = {k: v.clone().requires_grad_(True) for k, v in initial_guess(model, X).items()}
    ground = ground_for_feet(heightmap)
    face_ids, toe_heel_ids = model.coco_face_vertices, model.foot_keypoint_vertices
    sole_ids = torch.as_tensor(np.concatenate(foot_vertex_sets(model.weights.cpu().numpy())), device=device)
    vertex_ids = torch.cat([face_ids, toe_heel_ids, sole_ids])
    toes_at = slice(len(face_ids), len(face_ids) + len(toe_heel_ids))
    fw = fit_weights
    # Stage (b) runs twice: first with a wide robust kernel (all of the body pulls), then
    # with a tight one (outlying keypoints stop pulling); reprojection scales along (px).
    stages = (("stage_a", iterations[0], 1.0), ("stage_b_wide", iterations[1] // 2, 0.5),
              ("stage_b", iterations[1], 0.05))
    history: dict[str, list[float]] = {name: [] for name, _, _ in stages}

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
            sq = ((keypoints - X) ** 2).sum(-1)
            if stage == "stage_a":
                loss = (w3[:, TORSO] * sq[:, TORSO]).sum() / w3[:, TORSO].sum().clamp(min=1e-6)
            else:
                loss = sum(_terms(keypoints, feet, soles, joints, scale_m).values())
            loss.backward()
            return loss
        return closure

    surface_feet = {}

    def _terms(keypoints, feet, soles, joints, scale_m):
        sq = ((keypoints - X) ** 2).sum(-1)
        terms = {"keypoints3d": fw.keypoints3d * (w3 * _robust(sq, scale_m)).sum() / w3.sum().clamp(min=1e-6) * 1e4}
        homo = torch.cat([keypoints, torch.ones_like(keypoints[..., :1])], -1)
        pix = torch.einsum("vtik,tjk->vtji", P, homo)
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
        # not inside it, so only shallow penetration counts. Summed over a foot's vertices:
        # a whole sole a centimetre down costs as much as a keypoint a few centimetres off.
        depth = height_lookup(ground, soles[..., :2]) - soles[..., 2]
        shallow = (depth < OVERHANG_M).to(depth.dtype)
        if scale_m < 0.1:
            terms["feet_above_ground"] = fw.feet_above_ground * (shallow * torch.relu(depth) ** 2).sum(-1).mean() * 1e2
        if "contact" in surface_feet and len(feet) > 1 and scale_m < 0.1:
            contact = surface_feet["contact"]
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
        optimizer = torch.optim.LBFGS([params[n] for n in names], lr=1.0, max_iter=n_iter, history_size=50,
                                      line_search_fn="strong_wolfe", tolerance_change=1e-12, tolerance_grad=1e-10)
        if stage == "stage_b":  # contacts from the feet as the wide stage left them
            with torch.no_grad():
                _, feet, _, _ = evaluate(True)
                surface = height_lookup(ground, feet[..., :2])
                surface_feet["contact"] = torch.as_tensor(
                    contact_frames(feet.cpu().numpy(), surface.cpu().numpy(), fps), device=device)
        closure = closure_for(stage, optimizer, scale_m)
        history[stage].append(float(closure().detach()))
        optimizer.step(closure)
        history[stage].append(float(closure().detach()))
    with torch.no_grad():
        keypoints, feet, soles, joints = evaluate(True)
        final_terms = {k: float(v) for k, v in _terms(keypoints, feet, soles, joints, stages[-1][2]).items()}
    return {**{k: v.detach().cpu().numpy() for k, v in params.items()},
            "joints": joints.cpu().numpy(), "keypoints": keypoints.cpu().numpy(), "feet": feet.cpu().numpy(),
            "contact": surface_feet["contact"].cpu().numpy(), "history": history, "terms": final_terms}
