"""SMPL's kinematic tree and the keypoint layout: COCO-WholeBody's body and feet (COCO-17, then six foot keypoints)."""

from __future__ import annotations

import numpy as np

# The arms, shoulder to wrist, left before right: in SMPL's joints and in COCO-17 alike.
ARM_JOINTS = ("left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist")
SMPL_JOINTS = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    *ARM_JOINTS,
    "left_hand",
    "right_hand",
)
JOINT_INDEX = {name: i for i, name in enumerate(SMPL_JOINTS)}
SMPL_PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)
NUM_JOINTS = len(SMPL_JOINTS)
NUM_BETAS = 10

COCO17 = (
    "nose",
    "left_eye",
    "right_eye",
    "left_ear",
    "right_ear",
    *ARM_JOINTS,
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
)
# COCO-17 says nothing about a foot's orientation; COCO-WholeBody (and OpenPose BODY_25,
# Halpe, BlazePose's heel and toe) add the toes and the heel, in this order, as 17..22.
FOOT_KEYPOINTS = ("left_big_toe", "left_small_toe", "left_heel", "right_big_toe", "right_small_toe", "right_heel")
KEYPOINTS = COCO17 + FOOT_KEYPOINTS
KEYPOINT_INDEX = {name: i for i, name in enumerate(KEYPOINTS)}
# COCO-17 body keypoints 5..16 taken from SMPL joints of the same name.
COCO_BODY_FROM_SMPL = tuple(SMPL_JOINTS.index(name) for name in COCO17[5:])
# Left/right partner of each keypoint (for flip augmentation and swap detection).
KEYPOINT_FLIP = tuple(
    KEYPOINT_INDEX[n.replace("left", "@").replace("right", "left").replace("@", "right")] for n in KEYPOINTS
)
# Each foot's contact points (heel, then big toe), as indices into FOOT_KEYPOINTS: left, right.
FOOT_CONTACT_FROM_KEYPOINTS = (2, 0, 5, 3)

# Vertex indices of real SMPL (DESIGN §6), as in SMPL-X's vertex_ids for SMPL: face and foot keypoints.
SMPL_COCO_FACE_VERTICES = (332, 2800, 6260, 583, 4071)  # nose, left eye, right eye, left ear, right ear
SMPL_FOOT_KEYPOINT_VERTICES = (3216, 3226, 3387, 6617, 6624, 6787)  # big toe, small toe, heel: left, right


def canonical_to_world(yaw) -> np.ndarray:
    """Rotation(s) (..., 3, 3) from SMPL's canonical frame (Y up, facing +Z) into the
    Z-up world, facing ``yaw`` (a scalar or an array of angles)."""
    c, s = np.cos(yaw), np.sin(yaw)
    zero, one = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([-s, zero, c], -1), np.stack([c, zero, s], -1), np.stack([zero, one, zero], -1)], -2)
