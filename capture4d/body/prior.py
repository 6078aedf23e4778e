"""The pose priors the body fits share: joint-angle limits, SMPLify's Gaussian-mixture prior, and
the robust kernel on squared residuals."""

from __future__ import annotations

import numpy as np
import torch

from .skeleton import JOINT_INDEX as J

# Joint-angle limits (radians) on each axis-angle component of the 23 body joints,
# the built-in pose prior: knees bend one way (+x), elbows one way each (about y). Ankles
# flex (x) but hardly twist (y) or roll (z), toes flex a little: the foot keypoints are
# noisy (a small toe 2 cm off rolls the foot 10 degrees), a rounded sole rolls without
# the height-map term noticing, and a simulator's box foot then digs an edge into the floor.
JOINT_LIMITS = np.tile(np.array([[-1.6, 1.6], [-1.0, 1.0], [-1.0, 1.0]]), (23, 1, 1))
for side, sign in (("left", 1), ("right", -1)):
    JOINT_LIMITS[J[f"{side}_knee"] - 1] = [[-0.05, 2.6], [-0.15, 0.15], [-0.15, 0.15]]
    JOINT_LIMITS[J[f"{side}_elbow"] - 1] = [[-0.4, 0.4], sorted([-2.6 * sign, 0.1 * sign]), [-0.6, 0.6]]
    JOINT_LIMITS[J[f"{side}_ankle"] - 1] = [[-1.6, 0.8], [-0.1, 0.1], [-0.1, 0.1]]
    JOINT_LIMITS[J[f"{side}_foot"] - 1] = [[-0.35, 0.35], [-0.1, 0.1], [-0.1, 0.1]]
    JOINT_LIMITS[J[f"{side}_shoulder"] - 1] = [[-1.6, 1.6], [-1.6, 1.6], [-1.8, 1.8]]


def matrix_to_axis_angle(rot: torch.Tensor) -> torch.Tensor:
    from scipy.spatial.transform import Rotation

    return torch.as_tensor(
        Rotation.from_matrix(rot.detach().cpu().numpy()).as_rotvec(), dtype=rot.dtype, device=rot.device
    )


def geman_mcclure(sq: torch.Tensor, scale: float) -> torch.Tensor:
    """Geman-McClure on squared residuals, in the residual's units squared."""
    return scale**2 * sq / (sq + scale**2)


def limit_penalty(body_pose: torch.Tensor) -> torch.Tensor:
    """The mean over frames of the squared distance of each joint angle beyond its limit."""
    limits = torch.as_tensor(JOINT_LIMITS, dtype=body_pose.dtype, device=body_pose.device)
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

    def to(self, device, dtype) -> GMMPrior:
        """This prior on ``device`` in ``dtype`` (the fit's)."""
        prior = object.__new__(GMMPrior)
        for name in ("means", "precisions", "constants"):
            setattr(prior, name, getattr(self, name).to(device=device, dtype=dtype))
        return prior

    def __call__(self, body_pose: torch.Tensor) -> torch.Tensor:
        diff = body_pose.reshape(len(body_pose), 1, -1) - self.means[None]
        mahalanobis = torch.einsum("tki,kij,tkj->tk", diff, self.precisions, diff)
        return (0.5 * mahalanobis + self.constants).min(dim=1).values.mean()
