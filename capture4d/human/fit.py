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

Each stage runs Levenberg-Marquardt on the stacked residuals (``_levenberg_marquardt``): the
body model's derivatives are analytic (``body.jacobian``), a frame's parameters touch only
its own residuals and its neighbours' temporal ones, so the normal equations are
block-banded over frames (plus the shared shape) and are solved in time linear in the
frames (``normal``), and built a chunk of frames at a time. The hinges (joint limits, feet in
the ground) are linearised where active; a step that crosses others is solved again with them.
A stage stops once a well-predicted step lowers its loss by less than ``tolerance`` of it (or
at its step budget). The body model skins only
the vertices the terms read: the face keypoints, the foot keypoints and each foot's convex
hull. Progress goes to the log (``capture4d.logs.Progress``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ..body.jacobian import (
    PARAMS,
    TRANSL,
    ancestry,
    frame_derivatives,
    joint_jacobian,
    shape_jacobian,
    vertex_jacobian,
)
from ..body.lbs import BodyModel
from ..body.skeleton import (
    COCO17,
    COCO_BODY_FROM_SMPL,
    FOOT_CONTACT_FROM_KEYPOINTS,
    JOINT_INDEX as J,
    canonical_to_world,
)
from ..body.prior import JOINT_LIMITS, GMMPrior, geman_mcclure, limit_penalty, matrix_to_axis_angle
from ..body.soles import foot_vertex_sets
from ..logs import Progress
from ..settings import FitBody, FitWeights, Stance, defaults
from .normal import NormalEquations, solve
from .stance import foot_contact, ground_for_feet

TORSO = (5, 6, 11, 12)  # COCO shoulders and hips
TOE_FLEX = (-0.35, 0.0, 0.35)  # the toes' joint-angle limits (below) and straight: the feet's hulls
OVERHANG_M = 0.1  # deeper below the height map than this, a foot is under something, not in it
# Frames whose Jacobians and rows are built together: each temporary then stays a few MB, below
# glibc's largest mmap threshold (32 MB), above which every temporary of a long sequence is mapped
# afresh and faulted in, and a step costs more per frame the longer the sequence.
CHUNK_FRAMES = 128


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
    return {
        "global_orient": matrix_to_axis_angle(rot),
        "body_pose": body_pose,
        "betas": betas,
        "transl": pelvis - rest[0],
    }


def height_lookup(heightmap: dict, xy: torch.Tensor) -> torch.Tensor:
    """Surface height under points (..., 2), bilinear. Cells with no surface read as the floor."""
    height = torch.as_tensor(
        np.where(np.isfinite(heightmap["height"]), heightmap["height"], heightmap["floor_z"]),
        dtype=xy.dtype,
        device=xy.device,
    )
    x0, y0, cell = float(heightmap["x"][0]), float(heightmap["y"][0]), float(heightmap["cell_m"])
    gx = ((xy[..., 0] - x0) / cell).clamp(0, height.shape[1] - 1.001)
    gy = ((xy[..., 1] - y0) / cell).clamp(0, height.shape[0] - 1.001)
    ix, iy = gx.floor().long(), gy.floor().long()
    fx, fy = gx - ix, gy - iy
    h00, h01 = height[iy, ix], height[iy, ix + 1]
    h10, h11 = height[iy + 1, ix], height[iy + 1, ix + 1]
    return (1 - fy) * ((1 - fx) * h00 + fx * h01) + fy * ((1 - fx) * h10 + fx * h11)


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
    rest = {
        "global_orient": np.zeros((len(TOE_FLEX), 3)),
        "body_pose": body_pose,
        "betas": np.zeros(model.shapedirs.shape[-1]),
        "transl": np.zeros((len(TOE_FLEX), 3)),
    }
    vertices = model.pose(rest)["vertices"]
    hulls = [
        ids[ConvexHull(posed[ids]).vertices]
        for ids in foot_vertex_sets(model.weights.cpu().numpy())
        for posed in vertices
    ]
    return np.unique(np.concatenate(hulls))


@dataclass
class _Stage:
    """One stage of the fit: its name, iteration budget, robust scale (m), and what it moves."""

    name: str
    iterations: int
    scale_m: float
    columns: torch.Tensor  # the frame parameters it moves (of jacobian.PARAMS)
    shape: bool  # whether it moves the shared shape

    @property
    def scene(self) -> bool:
        # Scene terms only once the body is in place (the tight stage): they are stiff.
        return self.scale_m < 0.1


def _stages(iterations: tuple[int, int], device: str) -> tuple[_Stage, ...]:
    """Stage (a), then (b) twice: first with a wide robust kernel (all of the body pulls), then
    with a tight one (outlying keypoints stop pulling); reprojection scales along (px). The
    tight pass keeps the shape as the wide one left it: shared by every frame, it would
    otherwise take up the scene terms, shortening the legs to lift all feet out of the floor
    at once, the ankles above their keypoints."""
    every = torch.arange(PARAMS, device=device)
    root = torch.cat([torch.arange(3, device=device), every[TRANSL]])
    return (
        _Stage("stage_a", iterations[0], 1.0, root, False),
        _Stage("stage_b_wide", max(iterations[1] // 2, 1), 0.5, every, True),
        _Stage("stage_b", iterations[1], 0.05, every, False),
    )


def _robust_weight(sq: torch.Tensor, scale: float) -> torch.Tensor:
    """d geman_mcclure / d sq: the weight of a squared residual in Gauss-Newton (IRLS)."""
    return scale**4 / (sq + scale**2) ** 2


class _SequenceProblem:
    """The fit's loss over the sequence and its Gauss-Newton normal equations. Frame t's
    parameters are ``x[t]``: global orientation, body pose, translation (jacobian.PARAMS)."""

    def __init__(
        self,
        model: BodyModel,
        data: dict[str, torch.Tensor],
        heightmap: dict,
        fit_weights: FitWeights,
        gmm: GMMPrior | None,
    ):
        self.model, self.fw, self.gmm = model, fit_weights, gmm
        self.X, self.w3, self.kp2, self.P, self.contact = (data[k] for k in ("X", "w3", "kp2", "P", "contact"))
        self.ground = ground_for_feet(heightmap)
        face_ids, toe_heel_ids = model.coco_face_vertices, model.foot_keypoint_vertices
        sole_ids = torch.as_tensor(foot_hull_vertices(model), device=self.X.device)
        self.vertex_ids = torch.cat([face_ids, toe_heel_ids, sole_ids])
        self.toes_at = slice(len(face_ids), len(face_ids) + len(toe_heel_ids))
        self.carried = ancestry(model)

    def outputs(self, x: torch.Tensor, betas: torch.Tensor) -> dict[str, torch.Tensor]:
        """Keypoints (T,23,3), the feet's contact points (T,4,3), the soles' hull vertices and the joints."""
        out = self.model(x[:, :3], x[:, 3 : TRANSL.start], betas, x[:, TRANSL], vertex_ids=self.vertex_ids)
        return self._assemble(out["vertices"], out["joints"])

    def _assemble(self, vertices: torch.Tensor, joints: torch.Tensor) -> dict[str, torch.Tensor]:
        """The outputs (or their derivatives) from those of the skinned vertices and the joints."""
        face, toes_heels = vertices[:, : self.toes_at.start], vertices[:, self.toes_at]
        keypoints = torch.cat([face, joints[:, list(COCO_BODY_FROM_SMPL)], toes_heels], 1)
        return {
            "keypoints": keypoints,
            "feet": toes_heels[:, list(FOOT_CONTACT_FROM_KEYPOINTS)],
            "soles": vertices[:, self.toes_at.stop :],
            "joints": joints,
        }

    def evaluate(self, stage: _Stage, x: torch.Tensor, betas: torch.Tensor) -> tuple[float, dict[str, torch.Tensor]]:
        """The stage's loss at (x, betas), and where its hinges are active there: the sole vertices
        in the ground (T, n) and the side of its limit each pose value is beyond (T, 69: -1, 0, 1)."""
        with torch.no_grad():
            out = self.outputs(x, betas)
            if stage.name == "stage_a":
                return float(self.torso_loss(out["keypoints"])), {}
            hinges = {"limits": self._beyond_limits(x)}
            if stage.scene:
                depth = height_lookup(self.ground, out["soles"][..., :2]) - out["soles"][..., 2]
                hinges["ground"] = (depth > 0) & (depth < OVERHANG_M)
            return float(sum(self.terms(out, x, betas, stage).values())), hinges

    def _beyond_limits(self, x: torch.Tensor) -> torch.Tensor:
        limits = torch.as_tensor(JOINT_LIMITS, dtype=x.dtype, device=x.device).reshape(-1, 2)
        pose = x[:, 3 : TRANSL.start]
        side = (pose > limits[:, 1]).to(torch.int8) - (pose < limits[:, 0]).to(torch.int8)
        return side if self.gmm is None else torch.zeros_like(side)

    def torso_loss(self, keypoints: torch.Tensor) -> torch.Tensor:
        sq = ((keypoints[:, TORSO] - self.X[:, TORSO]) ** 2).sum(-1)
        return (self.w3[:, TORSO] * sq).sum() / self.w3[:, TORSO].sum().clamp(min=1e-6)

    def terms(
        self, out: dict[str, torch.Tensor], x: torch.Tensor, betas: torch.Tensor, stage: _Stage
    ) -> dict[str, torch.Tensor]:
        """Every term of stage (b)'s loss."""
        fw, joints, body_pose = self.fw, out["joints"], x[:, 3 : TRANSL.start].reshape(len(x), 23, 3)
        sq = ((out["keypoints"] - self.X) ** 2).sum(-1)
        terms = {
            "keypoints3d": fw.keypoints3d
            * (self.w3 * geman_mcclure(sq, stage.scale_m)).sum()
            / self.w3.sum().clamp(min=1e-6)
            * 1e4
        }
        pix, _ = self._project(out["keypoints"])
        conf = self.kp2[..., 2]
        err2 = ((pix - self.kp2[..., :2]) ** 2).sum(-1)
        terms["reprojection"] = (
            fw.reprojection * (conf * geman_mcclure(err2, stage.scale_m * 200)).sum() / conf.sum().clamp(min=1e-6)
        )
        if len(joints) > 2:
            terms["velocity"] = fw.velocity * ((joints[1:] - joints[:-1]) ** 2).sum(-1).mean() * 1e2
            terms["acceleration"] = (
                fw.acceleration * ((joints[2:] - 2 * joints[1:-1] + joints[:-2]) ** 2).sum(-1).mean() * 1e2
            )
        terms["pose_prior"] = fw.pose_prior * (
            self.gmm(body_pose) if self.gmm is not None else limit_penalty(body_pose)
        )
        terms["pose_l2"] = fw.pose_l2 * (body_pose**2).sum(-1).sum(-1).mean()
        terms["shape"] = fw.shape * (betas**2).sum()
        if stage.scene:
            terms.update(self._scene_terms(out))
        return terms

    def _scene_terms(self, out: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """A height map is 2.5-D: a foot far below the surface is under an overhang (a seat),
        not inside it, so only shallow penetration counts. Summed over a foot's hull vertices:
        a whole sole a centimetre down costs as much as a keypoint a few centimetres off."""
        fw, soles, feet = self.fw, out["soles"], out["feet"]
        depth = height_lookup(self.ground, soles[..., :2]) - soles[..., 2]
        shallow = (depth < OVERHANG_M).to(depth.dtype)
        terms = {"feet_above_ground": fw.feet_above_ground * (shallow * torch.relu(depth) ** 2).sum(-1).mean() * 1e2}
        if len(feet) > 1:
            both = self.contact[1:] & self.contact[:-1]
            step = ((feet[1:] - feet[:-1]) ** 2).sum(-1)
            terms["feet_still"] = fw.feet_still * (step * both).sum() / both.sum().clamp(min=1) * 1e4
        return terms

    def _project(self, keypoints: torch.Tensor, at: slice = slice(None)) -> tuple[torch.Tensor, torch.Tensor]:
        """Pixels (V,T,J,2) of the keypoints of frames ``at`` in every view, and their derivatives (V,T,J,2,3)."""
        P = self.P[:, at, None]  # (V, T, 1, 3, 4)
        homo = (P[..., :3] @ keypoints[None, ..., None])[..., 0] + P[..., 3]
        depth = homo[..., 2:3].clamp(min=1e-3)
        pix = homo[..., :2] / depth
        in_front = (homo[..., 2:3] > 1e-3).to(pix.dtype)
        d_pix = (P[..., :2, :3] - in_front[..., None] * pix[..., None] * P[..., 2:3, :3]) / depth[..., None]
        return pix, d_pix

    def linearise(self, x: torch.Tensor, betas: torch.Tensor, shape: bool) -> dict:
        """The outputs, the kinematic state, and the derivatives of joints, keypoints and feet by
        each frame's parameters (T, n, 3, PARAMS); with ``shape``, of every output by the shape."""
        state = self.model.kinematics(x[:, :3], x[:, 3 : TRANSL.start], betas, self.vertex_ids)
        derivatives = frame_derivatives(state)
        joints = joint_jacobian(state, derivatives, self.carried)
        frames, count = len(x), self.toes_at.stop
        at = torch.arange(frames, device=x.device).repeat_interleave(count)
        rows = torch.arange(count, device=x.device).repeat(frames)
        marked = vertex_jacobian(self.model, state, derivatives, self.carried, at, self.vertex_ids[rows], rows)
        marked = marked.reshape(frames, count, 3, PARAMS)
        keypoints = torch.cat(
            [marked[:, : self.toes_at.start], joints[:, list(COCO_BODY_FROM_SMPL)], marked[:, self.toes_at]], 1
        )
        out = self.outputs(x, betas)
        lin: dict[str, Any] = {
            "out": out,
            "state": state,
            "derivatives": derivatives,
            "joints": joints,
            "keypoints": keypoints,
            "feet": keypoints[:, len(COCO17) :][:, list(FOOT_CONTACT_FROM_KEYPOINTS)],
        }
        if shape:  # d outputs / d shape, (T, n, 3, s) each
            d_joints, d_vertices = shape_jacobian(self.model, state, self.carried, self.vertex_ids)
            lin["shape"] = self._assemble(d_vertices, d_joints)
        return lin

    def normal_equations(
        self, stage: _Stage, x: torch.Tensor, betas: torch.Tensor, hinges: dict[str, torch.Tensor]
    ) -> NormalEquations:
        """Gauss-Newton's normal equations of the stage's loss at (x, betas), in all frame
        parameters (``restricted`` picks the stage's), with the hinge terms that ``hinges`` holds active.
        The Jacobians and the rows are built CHUNK_FRAMES frames at a time (with the two after them
        that the temporal rows reach); what the ground's rows need of each is kept (``chunks``)."""
        frames, torso = len(x), stage.name == "stage_a"
        normal = NormalEquations.zeros(frames, PARAMS, len(betas) if stage.shape else 0, 0 if torso else 2, x)
        self.chunks = []
        for start in range(0, frames, CHUNK_FRAMES):
            stop = min(start + CHUNK_FRAMES, frames)
            reach = stop if torso else min(stop + 2, frames)
            lin = self.linearise(x[start:reach], betas, stage.shape)
            self._keypoint_rows(normal.window(start, stop), lin, None if torso else stage.scale_m, slice(start, stop))
            if not torso:
                self._temporal_rows(normal.window(start, reach), lin, stage.scene, slice(start, stop))
            self.chunks.append((start, stop, {k: lin[k] for k in ("out", "state", "derivatives", "shape") if k in lin}))
        if not torso:
            self._prior_rows(normal, x, betas, stage.shape)
            self.add_hinges(normal, x, hinges)
        return normal

    def add_hinges(self, normal: NormalEquations, x: torch.Tensor, hinges: dict[str, torch.Tensor]) -> None:
        """Rows of the joint limits and the ground where ``hinges`` holds them, linearised at x (the last
        ``normal_equations``' point). A hinge not active at x (one a trial step crossed) enters at its
        boundary, residual 0: the rows then bound the penalty from above along the step."""
        for start, stop, lin in self.chunks if "ground" in hinges else ():
            if hinges["ground"][start:stop].any():
                self._ground_rows(normal.window(start, stop), lin, hinges["ground"][start:stop], len(x))
        side = hinges["limits"]
        if side.any():
            limits = torch.as_tensor(JOINT_LIMITS, dtype=x.dtype, device=x.device).reshape(-1, 2)
            pose = x[:, 3 : TRANSL.start]
            excess = torch.where(side > 0, (pose - limits[:, 1]).clamp(min=0), (pose - limits[:, 0]).clamp(max=0))
            excess = excess * (side != 0)
            weight = self.fw.pose_prior / len(x)
            torch.diagonal(normal.blocks[0], dim1=-2, dim2=-1)[:, 3 : TRANSL.start] += weight * (side != 0)
            normal.grad[:, 3 : TRANSL.start] += weight * excess

    def _keypoint_rows(self, normal: NormalEquations, lin: dict, scale_m: float | None, at: slice) -> None:
        """The 3D keypoints of the frames ``at`` (``lin``'s first), robust at ``scale_m`` (None: stage
        (a)'s torso, plain least squares), and each view's pixels of them (not in stage (a)): one 3 x 3
        form per keypoint."""
        count = at.stop - at.start
        keypoints, w3 = lin["out"]["keypoints"][:count], self.w3[at]
        residual = keypoints - self.X[at]
        if scale_m is None:
            torso = torch.zeros_like(w3)
            torso[:, TORSO] = w3[:, TORSO]
            weight = torso / self.w3[:, TORSO].sum().clamp(min=1e-6)
        else:
            weight = (
                self.fw.keypoints3d
                * 1e4
                / self.w3.sum().clamp(min=1e-6)
                * w3
                * _robust_weight((residual**2).sum(-1), scale_m)
            )
        eye = torch.eye(3, dtype=residual.dtype, device=residual.device)
        metric, pull = weight[..., None, None] * eye, weight[..., None] * residual
        if scale_m is not None and self.kp2.shape[0]:
            pix, d_pix = self._project(keypoints, at)  # (V, T, J, 2), (V, T, J, 2, 3)
            conf = self.kp2[:, at, :, 2]
            error = pix - self.kp2[:, at, :, :2]
            weight = (
                self.fw.reprojection
                / self.kp2[..., 2].sum().clamp(min=1e-6)
                * conf
                * _robust_weight((error**2).sum(-1), scale_m * 200)
            )
            weighted = d_pix * weight[..., None, None]
            metric = metric + (weighted.transpose(-1, -2) @ d_pix).sum(0)
            pull = pull + (weighted.transpose(-1, -2) @ error[..., None])[..., 0].sum(0)
        shape = lin["shape"]["keypoints"][:count] if "shape" in lin else None
        normal.add_points(lin["keypoints"][:count], metric, pull, shape)

    def _temporal_rows(self, normal: NormalEquations, lin: dict, scene: bool, at: slice) -> None:
        """Velocity and acceleration of the joints; with the scene terms, the feet still in contact:
        the rows that start at the frames ``at`` (``lin``'s first; it holds the frames they reach)."""
        frames, fw = len(self.X), self.fw
        if frames <= 2:
            return
        joints = lin["out"]["joints"]
        for weight, coeffs in ((fw.velocity, (-1.0, 1.0)), (fw.acceleration, (1.0, -2.0, 1.0))):
            rows = frames - len(coeffs) + 1
            if weight and at.start < rows:
                per_row = torch.full(
                    (min(at.stop, rows) - at.start, joints.shape[1]),
                    weight * 1e2 / (rows * joints.shape[1]),
                    dtype=joints.dtype,
                    device=joints.device,
                )
                self._stencil_rows(normal, lin, ("joints", joints), coeffs, per_row)
        if scene and fw.feet_still and at.start < frames - 1:
            both = (self.contact[1:] & self.contact[:-1]).to(normal.grad.dtype)
            self._stencil_rows(
                normal,
                lin,
                ("feet", lin["out"]["feet"]),
                (-1.0, 1.0),
                fw.feet_still * 1e4 * both[at.start : at.stop] / both.sum().clamp(min=1),
            )

    @staticmethod
    def _stencil_rows(
        normal: NormalEquations,
        lin: dict,
        points: tuple[str, torch.Tensor],
        coeffs: tuple[float, ...],
        weight: torch.Tensor,
    ) -> None:
        """Residuals sum_a coeffs[a] points[t + a] (T', n, 3), weighted per point (T', n): one row per
        row of ``weight``, from the first of ``points``."""
        name, values = points
        rows = len(weight)
        residual = torch.stack([c * values[a : a + rows] for a, c in enumerate(coeffs)]).sum(0)
        shape = None
        if "shape" in lin:
            shape = (
                torch.stack([c * lin["shape"][name][a : a + rows] for a, c in enumerate(coeffs)]).sum(0).flatten(1, 2)
            )
        normal.add_stencil(lin[name].flatten(1, 2), coeffs, residual.flatten(1), weight.repeat_interleave(3, -1), shape)

    def _prior_rows(self, normal: NormalEquations, x: torch.Tensor, betas: torch.Tensor, shape: bool) -> None:
        """The GMM pose prior (its best component per frame), the pose's and the shape's L2 (the
        joint limits are hinges: ``add_hinges``)."""
        fw, frames = self.fw, len(x)
        pose = x[:, 3 : TRANSL.start]
        hessian = normal.blocks[0][:, 3 : TRANSL.start, 3 : TRANSL.start]
        diagonal = torch.diagonal(hessian, dim1=-2, dim2=-1)
        if self.gmm is not None:
            diff = pose[:, None] - self.gmm.means[None]
            energy = 0.5 * torch.einsum("tki,kij,tkj->tk", diff, self.gmm.precisions, diff) + self.gmm.constants
            best = energy.argmin(1)
            precision = self.gmm.precisions[best] * (0.5 * fw.pose_prior / frames)
            hessian += precision
            normal.grad[:, 3 : TRANSL.start] += (precision @ diff[torch.arange(frames), best][..., None])[..., 0]
        diagonal += fw.pose_l2 / frames
        normal.grad[:, 3 : TRANSL.start] += fw.pose_l2 / frames * pose
        if shape:
            normal.shared += fw.shape * torch.eye(len(betas), dtype=x.dtype, device=x.device)
            normal.grad_shared += fw.shape * betas

    def _ground_rows(self, normal: NormalEquations, lin: dict, inside: torch.Tensor, frames: int) -> None:
        """Each sole vertex ``inside`` (T', n) the ground, of ``lin``'s first T' frames (of the
        sequence's ``frames``): its depth, by the height map's slope under it and its own height.
        Only those vertices are differentiated, packed per frame."""
        soles = lin["out"]["soles"]
        with torch.enable_grad():
            xy = soles[..., :2].detach().requires_grad_(True)
            height = height_lookup(self.ground, xy)
            slope = torch.autograd.grad(height.sum(), xy)[0]
        depth = height.detach() - soles[..., 2]
        frame, vertex = torch.nonzero(inside, as_tuple=True)
        slot = torch.cumsum(inside.to(torch.long), 1)[frame, vertex] - 1  # its place among its frame's
        rows = vertex + self.toes_at.stop
        jac = vertex_jacobian(
            self.model, lin["state"], lin["derivatives"], self.carried, frame, self.vertex_ids[rows], rows
        )

        def packed(rows: torch.Tensor) -> torch.Tensor:  # (P, n) -> (T, k, n)
            out = torch.zeros(len(inside), int(slot.max()) + 1, rows.shape[-1], dtype=rows.dtype, device=rows.device)
            out[frame, slot] = rows
            return out

        def down(d: torch.Tensor) -> torch.Tensor:  # d depth from d vertex (P, 3, n)
            return slope[frame, vertex, 0, None] * d[:, 0] + slope[frame, vertex, 1, None] * d[:, 1] - d[:, 2]

        shape = packed(down(lin["shape"]["soles"][frame, vertex])) if "shape" in lin else None
        at = depth[frame, vertex, None]
        residual = packed(torch.where(at < OVERHANG_M, at.clamp(min=0), 0))[..., 0]  # 0: at the boundary
        weight = packed(torch.ones_like(at))[..., 0] * (self.fw.feet_above_ground * 1e2 / frames)
        normal.add(torch.arange(len(inside), device=soles.device), packed(down(jac))[None], residual, weight, shape)


def _restricted(normal: NormalEquations, columns: torch.Tensor) -> NormalEquations:
    """The normal equations in the frame parameters ``columns`` only (the others held)."""
    if len(columns) == normal.grad.shape[1]:
        return normal
    return NormalEquations(
        [block[:, columns][:, :, columns] for block in normal.blocks],
        normal.grad[:, columns],
        normal.cross[:, columns],
        normal.shared,
        normal.grad_shared,
    )


def _crossed(modelled: dict[str, torch.Tensor], trial: dict[str, torch.Tensor]) -> dict[str, torch.Tensor] | None:
    """The hinges active at ``trial`` that ``modelled`` does not hold (None if there are none)."""
    crossed = {name: torch.where(held != 0, 0, trial[name]) for name, held in modelled.items()}
    return crossed if any(bool(v.any()) for v in crossed.values()) else None


def _union(hinges: dict[str, torch.Tensor], more: dict[str, torch.Tensor] | None) -> dict[str, torch.Tensor]:
    """The hinges that either holds."""
    if more is None:
        return hinges
    return {name: torch.where(held != 0, held, more[name]) for name, held in hinges.items()}


def _levenberg_marquardt(
    problem: _SequenceProblem, stage: _Stage, x: torch.Tensor, betas: torch.Tensor, tolerance: float, progress: Progress
) -> tuple[torch.Tensor, torch.Tensor, list[float], int]:
    """Levenberg-Marquardt on the stage's loss: each step solves the damped Gauss-Newton normal
    equations (robust terms reweighted, the hinges of the joint limits and the ground linearised
    where they are active) and is kept only if it lowers the loss. A rejected step that crossed
    hinges its model did not hold (a foot into the floor, a joint past its limit) is solved again,
    once (each solve costs a factorisation; refusals grow with the frames), with them at their
    boundary, at the same damping; those stay in the next step's model (a foot on the floor
    usually still is). Otherwise a rejected step grows the damping, which follows
    the ratio of actual to predicted gain (Nielsen). The stage stops once a step gains less than
    ``tolerance`` of the loss as its model predicted (ratio >= 0.25) at the damping it started
    with: a shortened or mispredicted step gaining little is no sign of convergence. Returns the
    fit, the loss before and after, and the steps taken."""
    cost, hinges = problem.evaluate(stage, x, betas)
    first, damping, growth, done = cost, 1e-3, 2.0, 0
    while done < stage.iterations:
        normal, modelled, shortened = problem.normal_equations(stage, x, betas, hinges), hinges, False
        while damping < 1e10:
            dx, d_shape, predicted = solve(_restricted(normal, stage.columns), damping)
            trial_x = x.clone()
            trial_x[:, stage.columns] += dx
            trial_betas = betas + d_shape if stage.shape else betas
            trial, trial_hinges = problem.evaluate(stage, trial_x, trial_betas)
            if trial < cost:
                break
            crossed = _crossed(modelled, trial_hinges) if modelled is hinges else None
            if crossed is not None:
                normal = normal.clone()
                problem.add_hinges(normal, x, crossed)
                modelled = _union(modelled, crossed)
                continue
            damping, growth, shortened = damping * growth, growth * 2, True  # a shorter step
        else:
            break  # no damped step lowers the loss: converged as far as float precision goes
        ratio = (cost - trial) / max(predicted, 1e-300)
        damping, growth = damping * max(1 / 3, 1 - (2 * min(ratio, 1.0) - 1) ** 3), 2.0
        hinges = _union(trial_hinges, _crossed(hinges, modelled))
        done, gained, cost, x, betas = done + 1, cost - trial, trial, trial_x, trial_betas
        progress(done, loss=cost)
        if gained <= tolerance * cost and ratio >= 0.25 and not shortened:
            break
    progress.done(done, loss=cost)
    return x, betas, [first, cost], done


def _budget(iterations: tuple[int, int] | None, tolerance: float | None) -> tuple[tuple[int, int], float]:
    """The fit's iteration budget (stage a, stage b) and tolerance: ``fit``'s defaults where not given."""
    config = defaults(FitBody)
    default_iterations = (config.iterations_stage_a, config.iterations_stage_b)
    return iterations or default_iterations, config.tolerance if tolerance is None else tolerance


def fit(
    model: BodyModel,
    keypoints3d: np.ndarray,
    weights3d: np.ndarray,
    keypoints2d: np.ndarray,
    projections: np.ndarray,
    heightmap: dict,
    fps: float,
    fit_weights: FitWeights,
    gmm: GMMPrior | None = None,
    iterations: tuple[int, int] | None = None,
    device: str = "cpu",
    tolerance: float | None = None,
    contact: np.ndarray | None = None,
    dtype: torch.dtype | None = None,
) -> dict:
    """Fit the sequence. keypoints3d (T,23,3), weights3d (T,23), keypoints2d (V,T,23,3), projections (V,T,3,4),
    keypoints in the KEYPOINTS layout (a weight of 0 ignores a keypoint). ``contact`` (T,4) bool holds the
    feet still (left heel, left toe, right heel, right toe); by default found from the keypoints
    (``stance.foot_contact`` at the default ``fit.stance`` settings). ``iterations`` (stage a, stage
    b) and ``tolerance`` default to ``fit``'s. ``dtype``: float64 unless given (the normal
    equations square the problem's condition number)."""
    dtype = dtype or torch.float64
    iterations, tolerance = _budget(iterations, tolerance)
    model = model.to(device=device, dtype=dtype)
    if contact is None:
        contact = foot_contact(keypoints3d, fps, heightmap, np.asarray(weights3d) > 0, defaults(Stance))
    data = {"X": keypoints3d, "w3": weights3d, "kp2": keypoints2d, "P": projections}
    data = {k: torch.as_tensor(v, dtype=dtype, device=device) for k, v in data.items()}
    data["contact"] = torch.as_tensor(contact, dtype=torch.bool, device=device)
    problem = _SequenceProblem(model, data, heightmap, fit_weights, gmm.to(device, dtype) if gmm is not None else None)
    guess = initial_guess(model, data["X"])
    x = torch.cat([guess["global_orient"], guess["body_pose"].flatten(1), guess["transl"]], 1)
    betas = guess["betas"]
    history: dict[str, list[float]] = {}
    used: dict[str, int] = {}
    stages = _stages(iterations, device)
    for stage in stages:
        progress = Progress(f"fit {stage.name}", stage.iterations)
        x, betas, history[stage.name], used[stage.name] = _levenberg_marquardt(
            problem, stage, x, betas, tolerance, progress
        )
    with torch.no_grad():
        out = problem.outputs(x, betas)
        final_terms = {k: float(v) for k, v in problem.terms(out, x, betas, stages[-1]).items()}
    params = {
        "global_orient": x[:, :3],
        "body_pose": x[:, 3 : TRANSL.start].reshape(len(x), 23, 3),
        "betas": betas,
        "transl": x[:, TRANSL],
    }
    return {
        **{k: v.cpu().numpy() for k, v in params.items()},
        **{k: out[k].cpu().numpy() for k in ("joints", "keypoints", "feet")},
        "contact": data["contact"].cpu().numpy(),
        "history": history,
        "iterations": used,
        "terms": final_terms,
    }
