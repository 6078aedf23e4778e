"""Where a foot touches the ground, and the point that stands on a contact marker.

The paper aligns "the center of lowest point on both feet" with a contact marker. A flat
foot has no single lowest point (its lowest vertex jumps between heel and toe from frame to
frame), and the centroid of the vertices near the sole's lowest follows the mesh's vertex
density, not the foot (on the stand-in it sat 3.8 cm from the middle of the foot). Each foot's
contact point is therefore the midpoint of its heel and big toe (the foot keypoints, so body,
detector and annotation mean the same point) at the lower of the two heights: its lowest
point when it stands on heel or toes, the sole when flat. A marker meets the centre of both
feet's points (the paper's protocol), or one foot's when the performer stood on it with one.
"""

from __future__ import annotations

import numpy as np

from .skeleton import JOINT_INDEX

FEET = ("both", "left", "right")
_FOOT_JOINTS = {"left": ("left_ankle", "left_foot"), "right": ("right_ankle", "right_foot")}


def foot_vertex_sets(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertex ids of the left and right foot: those skinned mostly to the ankle or foot joint."""
    dominant = np.asarray(weights).argmax(1)
    left, right = (
        np.flatnonzero(np.isin(dominant, [JOINT_INDEX[j] for j in _FOOT_JOINTS[side]])) for side in ("left", "right")
    )
    return left, right


def foot_points(feet: np.ndarray) -> np.ndarray:
    """Each foot's contact point (..., 2: left, right, 3) from the heel and big toe (..., 4, 3:
    left heel, left toe, right heel, right toe, as ``BodyModel.feet`` and body.npz's ``feet``)."""
    pairs = np.asarray(feet).reshape(*np.shape(feet)[:-2], 2, 2, 3)
    return np.concatenate([pairs[..., :2].mean(-2), pairs[..., 2].min(-1, keepdims=True)], -1)


def contact_point(feet: np.ndarray, foot: str = "both") -> np.ndarray:
    """The point (..., 3) that stands on a marker: the centre of both feet's points, or one foot's."""
    points = foot_points(feet)
    if foot == "both":
        return points.mean(-2)
    return points[..., FEET.index(foot) - 1, :]
