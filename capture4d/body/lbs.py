"""SMPL forward kinematics and linear blend skinning in PyTorch, batched over frames."""

from __future__ import annotations

import numpy as np
import torch

from .model_file import BodyModelData
from .skeleton import COCO_BODY_FROM_SMPL, FOOT_CONTACT_FROM_KEYPOINTS, NUM_JOINTS


def axis_angle_to_matrix(aa: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula for (..., 3) axis-angle vectors, smooth at zero angle."""
    angle2 = (aa * aa).sum(-1, keepdim=True)
    angle = torch.sqrt(angle2 + 1e-16)
    # sin(x)/x and (1 - cos x)/x^2 with their Taylor series near zero.
    small = angle2 < 1e-8
    a = torch.where(small, 1 - angle2 / 6, torch.sin(angle) / angle)
    b = torch.where(small, 0.5 - angle2 / 24, (1 - torch.cos(angle)) / (angle2 + 1e-16))
    x, y, z = aa.unbind(-1)
    zero = torch.zeros_like(x)
    skew = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(*aa.shape[:-1], 3, 3)
    eye = torch.eye(3, dtype=aa.dtype, device=aa.device).expand_as(skew)
    return eye + a[..., None] * skew + b[..., None] * (skew @ skew)


class BodyModel(torch.nn.Module):
    """An SMPL-layout model. ``forward`` returns world vertices and joints per frame.

    ``global_orient`` rotates the canonical (Y-up) body about its root joint into the
    world; ``transl`` is then added, so the pelvis lands at ``J0(betas) + transl``.
    """

    # Buffers (register_buffer), declared for the type checker.
    v_template: torch.Tensor
    shapedirs: torch.Tensor
    posedirs: torch.Tensor
    J_regressor: torch.Tensor
    weights: torch.Tensor
    faces: torch.Tensor
    coco_face_vertices: torch.Tensor
    foot_keypoint_vertices: torch.Tensor
    foot_vertices: torch.Tensor

    def __init__(self, data: BodyModelData, dtype: torch.dtype = torch.float32):
        super().__init__()
        self.data = data
        self.parents = list(data.parents)
        as_t = lambda a: torch.as_tensor(a, dtype=dtype)  # noqa: E731
        self.register_buffer("v_template", as_t(data.v_template))
        self.register_buffer("shapedirs", as_t(data.shapedirs))
        self.register_buffer("posedirs", as_t(data.posedirs.reshape(len(data.v_template) * 3, -1).T))
        self.register_buffer("J_regressor", as_t(data.J_regressor))
        self.register_buffer("weights", as_t(data.weights))
        self.register_buffer("faces", torch.as_tensor(data.faces, dtype=torch.long))
        self.register_buffer("coco_face_vertices", torch.as_tensor(data.coco_face_vertices))
        self.register_buffer("foot_keypoint_vertices", torch.as_tensor(data.foot_keypoint_vertices))
        self.register_buffer("foot_vertices", self.foot_keypoint_vertices[list(FOOT_CONTACT_FROM_KEYPOINTS)])

    def rest_joints(self, betas: torch.Tensor) -> torch.Tensor:
        """Joints of the shaped body in the canonical rest pose, (..., 24, 3)."""
        v_shaped = self.v_template + torch.einsum("vck,...k->...vc", self.shapedirs, betas)
        return torch.einsum("jv,...vc->...jc", self.J_regressor, v_shaped)

    def kinematics(
        self,
        global_orient: torch.Tensor,
        body_pose: torch.Tensor,
        betas: torch.Tensor,
        vertex_ids: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """What skinning needs, before ``transl``: per frame the joint rotations ``rot`` (T,24,3,3),
        their axis-angles ``pose``, world rotations ``g_rot`` and positions ``g_pos``, the shaped
        ``rest`` joints, and the selected vertices' shaped and pose-corrected rest positions
        ``v_posed`` (T,n,3)."""
        frames = global_orient.shape[0]
        if betas.dim() == 1:  # one shape for the sequence: shape the template once
            v_shaped = (self.v_template + torch.einsum("vck,k->vc", self.shapedirs, betas))[None]
        else:
            v_shaped = self.v_template + torch.einsum("vck,tk->tvc", self.shapedirs, betas)
        rest = torch.einsum("jv,tvc->tjc", self.J_regressor, v_shaped).expand(frames, -1, -1)
        pose = torch.cat([global_orient[:, None], body_pose.reshape(frames, NUM_JOINTS - 1, 3)], 1)
        rot = axis_angle_to_matrix(pose)  # (T, 24, 3, 3)

        # Chain the rigid transforms down the tree: G_j = G_parent [R_j | J_j - J_parent].
        rel = rest.clone()
        rel[:, 1:] = rest[:, 1:] - rest[:, self.parents[1:]]
        global_rot = [rot[:, 0]]
        global_pos = [rel[:, 0]]
        for j in range(1, NUM_JOINTS):
            p = self.parents[j]
            global_rot.append(global_rot[p] @ rot[:, j])
            global_pos.append(global_pos[p] + (global_rot[p] @ rel[:, j, :, None])[..., 0])
        ids = slice(None) if vertex_ids is None else vertex_ids
        eye = torch.eye(3, dtype=rot.dtype, device=rot.device)
        pose_feature = (rot[:, 1:] - eye).reshape(frames, -1)
        posedirs = self.posedirs.reshape(-1, self.v_template.shape[0], 3)[:, ids].reshape(pose_feature.shape[1], -1)
        v_posed = v_shaped[:, ids] + (pose_feature @ posedirs).reshape(frames, -1, 3)
        return {
            "pose": pose,
            "rot": rot,
            "g_rot": torch.stack(global_rot, 1),
            "g_pos": torch.stack(global_pos, 1),
            "rest": rest,
            "v_posed": v_posed,
        }

    def forward(
        self,
        global_orient: torch.Tensor,
        body_pose: torch.Tensor,
        betas: torch.Tensor,
        transl: torch.Tensor,
        vertex_ids: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """global_orient (T,3), body_pose (T,23,3), betas (10,) or (T,10), transl (T,3).

        ``vertex_ids`` skins only those vertices (fitting needs a handful, not all).
        """
        state = self.kinematics(global_orient, body_pose, betas, vertex_ids)
        g_rot, g_pos, rest = state["g_rot"], state["g_pos"], state["rest"]
        joints = g_pos + transl[:, None]
        weights = self.weights[slice(None) if vertex_ids is None else vertex_ids]
        # Skinning transform of joint j maps a rest-pose point x to G_j (x - J_j).
        skin_pos = g_pos - (g_rot @ rest[..., None])[..., 0]
        blend_rot = torch.einsum("vj,tjab->tvab", weights, g_rot)
        blend_pos = torch.einsum("vj,tja->tva", weights, skin_pos)
        vertices = (blend_rot @ state["v_posed"][..., None])[..., 0] + blend_pos + transl[:, None]
        return {"vertices": vertices, "joints": joints, "joint_rotations": g_rot}

    def pose(self, body: dict) -> dict[str, np.ndarray]:
        """The posed ``vertices``, ``joints`` and ``joint_rotations`` (arrays, no gradient) of
        SMPL parameters given as arrays: ``global_orient``, ``body_pose``, ``betas``, ``transl``."""
        with torch.no_grad():
            out = self(
                *(
                    torch.as_tensor(body[k], dtype=self.v_template.dtype, device=self.v_template.device)
                    for k in ("global_orient", "body_pose", "betas", "transl")
                )
            )
        return {k: v.cpu().numpy() for k, v in out.items()}

    def keypoints(self, vertices: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        """Keypoints (T, 23, 3) in the KEYPOINTS layout: face and feet from vertices, the rest from joints."""
        face = vertices[:, self.coco_face_vertices]
        body = joints[:, list(COCO_BODY_FROM_SMPL)]
        return torch.cat([face, body, vertices[:, self.foot_keypoint_vertices]], 1)

    def feet(self, vertices: torch.Tensor) -> torch.Tensor:
        """Foot contact points (T, 4, 3): left heel, left toe, right heel, right toe."""
        return vertices[:, self.foot_vertices]
