"""Analytic derivatives of SMPL's joints and skinned vertices with respect to each frame's
pose (the 24 joints' axis-angles, global orientation first) and translation.

A frame's parameters move only that frame's points, so a point's derivatives are a (3, 75)
block per frame: columns ``3k..3k+2`` joint k's axis-angle, ``72..74`` the translation.
Turning joint k by a small world-axis angle w moves everything it carries about its joint
position J_k: a skinned vertex by w x sum_{j below k} w_vj (q_vj - J_k), where q_vj is the
vertex as joint j alone would place it; a pose-corrective offset (``posedirs``) adds its own
term. The axis-angle enters through SO(3)'s right Jacobian, exact at any angle.
"""

from __future__ import annotations

import torch

from .lbs import BodyModel
from .skeleton import NUM_JOINTS

PARAMS = 3 * NUM_JOINTS + 3  # per frame: 24 axis-angles, then the translation
TRANSL = slice(3 * NUM_JOINTS, PARAMS)


def _skew(v: torch.Tensor) -> torch.Tensor:
    x, y, z = v.unbind(-1)
    zero = torch.zeros_like(x)
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(*v.shape[:-1], 3, 3)


def right_jacobian(aa: torch.Tensor) -> torch.Tensor:
    """SO(3)'s right Jacobian (..., 3, 3): exp([a + da]) = exp([a]) exp([Jr(a) da]) to first order."""
    angle2 = (aa * aa).sum(-1, keepdim=True)[..., None]
    angle = torch.sqrt(angle2 + 1e-16)
    small = angle2 < 1e-8
    b = torch.where(small, 0.5 - angle2 / 24, (1 - torch.cos(angle)) / (angle2 + 1e-16))
    c = torch.where(small, 1 / 6 - angle2 / 120, (angle - torch.sin(angle)) / (angle2 * angle + 1e-24))
    skew = _skew(aa)
    eye = torch.eye(3, dtype=aa.dtype, device=aa.device)
    return eye - b * skew + c * (skew @ skew)


def ancestry(model: BodyModel) -> torch.Tensor:
    """(24, 24) with [j, k] = 1 where joint k is joint j or one of its ancestors."""
    carried = torch.zeros(NUM_JOINTS, NUM_JOINTS, dtype=model.weights.dtype, device=model.weights.device)
    for j in range(NUM_JOINTS):
        k = j
        while k >= 0:
            carried[j, k] = 1.0
            k = model.parents[k]
    return carried


def frame_derivatives(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Per frame and joint: ``axes`` (T, 24, 3, 3), whose column i is the world axis about which
    joint k turns per unit of its axis-angle component i, and ``d_rot`` (T, 23, 3, 9), dR_k / d a_i
    (flattened) of every joint but the root: R_k [Jr(a_k) e_i]x."""
    right = right_jacobian(state["pose"])
    d_rot = state["rot"][:, 1:, None] @ _skew(right[:, 1:].transpose(-1, -2))
    return {"axes": state["g_rot"] @ right, "d_rot": d_rot.flatten(-2)}


def joint_jacobian(
    state: dict[str, torch.Tensor], derivatives: dict[str, torch.Tensor], carried: torch.Tensor
) -> torch.Tensor:
    """d joints / d frame parameters, (T, 24, 3, 75)."""
    g_pos = state["g_pos"]
    arm = (g_pos[:, :, None] - g_pos[:, None]) * carried[None, :, :, None]  # (T, j, k, 3)
    axes = derivatives["axes"].transpose(-1, -2)[:, None]  # (T, 1, k, i, c)
    turn = torch.linalg.cross(axes, arm[..., None, :].expand_as(axes.expand(-1, NUM_JOINTS, -1, -1, -1)))
    frames = len(g_pos)  # turn (T, j, k, i, c): axis_i x arm
    jac = torch.zeros(frames, NUM_JOINTS, 3, PARAMS, dtype=g_pos.dtype, device=g_pos.device)
    jac[..., : TRANSL.start] = turn.permute(0, 1, 4, 2, 3).reshape(frames, NUM_JOINTS, 3, -1)
    jac[..., TRANSL] = torch.eye(3, dtype=g_pos.dtype, device=g_pos.device)
    return jac


def vertex_jacobian(
    model: BodyModel,
    state: dict[str, torch.Tensor],
    derivatives: dict[str, torch.Tensor],
    carried: torch.Tensor,
    frames: torch.Tensor,
    vertices: torch.Tensor,
    rows: torch.Tensor,
) -> torch.Tensor:
    """d vertex / d frame parameters, (P, 3, 75), for P (frame, vertex) pairs: ``frames`` (P,),
    ``vertices`` (P,) the model's vertex ids and ``rows`` (P,) their index in ``state["v_posed"]``."""
    # A vertex hangs on a few joints (SMPL: at most 4): only those are placed.
    weights, joint = model.weights[vertices].topk(min(4, NUM_JOINTS), dim=1)
    g_pos = state["g_pos"][frames]
    hung = (frames[:, None], joint)
    v_posed = state["v_posed"][frames, rows]  # (P, 3)
    placed = (state["g_rot"][hung] @ (v_posed[:, None] - state["rest"][hung])[..., None])[..., 0] + state["g_pos"][
        hung
    ]  # (P, n, 3): the vertex as joint n alone would place it
    below = carried[joint] * weights[..., None]  # (P, n, k)
    arm = torch.einsum("pnk,pnc->pkc", below, placed) - below.sum(1)[..., None] * g_pos
    axes = derivatives["axes"][frames].transpose(-1, -2)  # (P, k, i, c)
    turn = torch.linalg.cross(axes, arm[:, :, None].expand_as(axes))  # (P, k, i, c): axis_i x arm
    jac = torch.zeros(len(frames), 3, PARAMS, dtype=g_pos.dtype, device=g_pos.device)
    jac[..., : TRANSL.start] = turn.permute(0, 3, 1, 2).reshape(len(frames), 3, -1)
    jac[..., TRANSL] = torch.eye(3, dtype=g_pos.dtype, device=g_pos.device)
    # The pose correctives: v_posed moves with (R_k - I) of every joint but the root, and
    # the vertex's blended rotation carries it.
    posedirs = model.posedirs.reshape(NUM_JOINTS - 1, 9, -1, 3)[:, :, vertices]  # (23, 9, P, 3)
    d_posed = torch.einsum("kepc,pkie->pcki", posedirs, derivatives["d_rot"][frames])  # (P, 3, 23, i)
    blend = torch.einsum("pn,pnab->pab", weights, state["g_rot"][hung])
    jac[..., 3 : TRANSL.start] += (blend @ d_posed.flatten(-2)).reshape(len(frames), 3, -1)
    return jac


def shape_jacobian(
    model: BodyModel, state: dict[str, torch.Tensor], carried: torch.Tensor, vertex_ids: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """d joints (T, 24, 3, s) and d vertices (T, n, 3, s) / d shape, the pose held. The rest joints
    are linear in the shape (J = J_regressor (template + shapedirs shape)), each joint sits at its
    parent's rotation times its rest offset from the parent, and a vertex at sum_j w_vj
    (G_j (v - J_j) + g_j) with v's shaped rest position: all linear in the shape as well."""
    d_rest = torch.einsum("jv,vcs->jcs", model.J_regressor, model.shapedirs)  # (24, 3, s)
    parents = list(model.parents[1:])
    g_rot = state["g_rot"]
    # Joint k's own offset from its parent, turned by the parent: the root's is its rest position.
    offset = torch.cat(
        [d_rest[None, :1].expand(len(g_rot), -1, -1, -1), g_rot[:, parents] @ (d_rest[1:] - d_rest[parents])], 1
    )
    joints = torch.einsum("jk,tkcs->tjcs", carried, offset)
    weights = model.weights[vertex_ids]
    blend = torch.einsum("vj,tjab->tvab", weights, g_rot)
    vertices = blend @ model.shapedirs[vertex_ids] + torch.einsum(
        "vj,tjcs->tvcs", weights, joints - g_rot @ d_rest[None]
    )
    return joints, vertices
