"""SMPL motion in the Z-up world as simulator clips: MuJoCo qpos, AMASS and PHC dictionaries.

SMPL's global rotation of a joint maps the canonical (Y-up) body into the world; the
MJCF humanoid's body of that joint has world rotation ``G @ C.T`` (C = ``capture4d.sim.
humanoid.C``), and a joint's local rotation ``R`` becomes ``C @ R @ C.T`` in MJCF
frames, split into hinge angles as intrinsic Euler angles in the joint's
``HINGE_ORDER`` ("yxz" for a leg: ``R = Ry(a) @ Rx(b) @ Rz(c)``, scipy's "YXZ").
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..body.skeleton import NUM_JOINTS
from .humanoid import BODY_ORDER, HINGE_ORDER, C

_HINGE_BODIES = np.array(BODY_ORDER[1:]) - 1  # body_pose row of each MJCF body after the pelvis
# The MJCF bodies after the pelvis, grouped by their hinge order (scipy's sequence).
_EULER_GROUPS = {
    order.upper(): np.array([k for k, j in enumerate(BODY_ORDER[1:]) if HINGE_ORDER[j] == order])
    for order in sorted(set(HINGE_ORDER))
}


def smpl_to_qpos(global_orient: np.ndarray, body_pose: np.ndarray, pelvis: np.ndarray) -> np.ndarray:
    """MuJoCo qpos (T, 7 + 69) of the humanoid: the pelvis's world position (T, 3), its
    world quaternion (w, x, y, z), then the hinge angles body by body in MJCF order
    (``capture4d.sim.humanoid.HINGES``)."""
    frames = len(global_orient)
    root = Rotation.from_rotvec(global_orient).as_matrix() @ C.T
    local = Rotation.from_rotvec(np.reshape(body_pose, (-1, 3))).as_matrix().reshape(frames, NUM_JOINTS - 1, 3, 3)
    local = C @ local[:, _HINGE_BODIES] @ C.T
    angles = np.empty((frames, len(_HINGE_BODIES), 3))
    for seq, bodies in _EULER_GROUPS.items():
        angles[:, bodies] = (
            Rotation.from_matrix(local[:, bodies].reshape(-1, 3, 3)).as_euler(seq).reshape(frames, -1, 3)
        )
    quat = Rotation.from_matrix(root).as_quat(canonical=True, scalar_first=True)  # w >= 0
    return np.concatenate([pelvis, quat, angles.reshape(frames, -1)], axis=1)


def qpos_to_smpl(qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inverse of ``smpl_to_qpos``: global_orient (T, 3), body_pose (T, 23, 3) and the
    pelvis's world position (T, 3); SMPL's ``transl`` is that minus the rest pelvis."""
    frames = len(qpos)
    root = Rotation.from_quat(qpos[:, 3:7], scalar_first=True).as_matrix() @ C
    angles = qpos[:, 7:].reshape(frames, -1, 3)
    local = np.empty((frames, len(_HINGE_BODIES), 3, 3))
    for seq, bodies in _EULER_GROUPS.items():
        local[:, bodies] = (
            Rotation.from_euler(seq, angles[:, bodies].reshape(-1, 3)).as_matrix().reshape(frames, -1, 3, 3)
        )
    body_pose = np.empty((frames, NUM_JOINTS - 1, 3))
    body_pose[:, _HINGE_BODIES] = (
        Rotation.from_matrix((C.T @ local @ C).reshape(-1, 3, 3)).as_rotvec().reshape(frames, -1, 3)
    )
    return Rotation.from_matrix(root).as_rotvec(), body_pose, qpos[:, :3].copy()


def amass_motion(
    global_orient: np.ndarray, body_pose: np.ndarray, transl: np.ndarray, betas: np.ndarray, fps: float
) -> dict:
    """An AMASS-style clip. AMASS's world is Z-up and its root orientation already holds
    the turn from SMPL's Y-up canonical frame, exactly this project's convention, so
    the parameters go in as they are. ``poses`` is SMPL's 24 joints (T, 72); readers
    of SMPL-H files use its first 66 numbers (root and 21 body joints) the same way."""
    frames = len(global_orient)
    return {
        "poses": np.concatenate([global_orient, np.reshape(body_pose, (frames, -1))], axis=1).astype(float),
        "trans": np.asarray(transl, dtype=float),
        "betas": np.asarray(betas, dtype=float),
        "gender": "neutral",
        "mocap_framerate": float(fps),
    }


def phc_motion(
    global_orient: np.ndarray,
    body_pose: np.ndarray,
    pelvis: np.ndarray,
    betas: np.ndarray,
    joint_rotations: np.ndarray,
    fps: float,
) -> dict:
    """A PHC / SMPLSim motion entry. ``root_trans_offset`` is the root body's (pelvis's)
    world position (T, 3), as PHC's AMASS converter writes it (``trans`` plus the rest
    pelvis offset) and its motion library reads it. ``pose_aa`` (T, 72) is in SMPL joint order;
    ``pose_quat_global`` (T, 24, 4) holds each MJCF body's world rotation (x, y, z, w, as
    scipy and PHC store them) in MJCF body order, as PHC does: SMPL's global joint
    rotations ``joint_rotations`` (T, 24, 3, 3) times ``C.T``, which is PHC's "upright
    start" correction (C is the quaternion (0.5, 0.5, 0.5, 0.5))."""
    frames = len(global_orient)
    bodies = np.asarray(joint_rotations)[:, list(BODY_ORDER)] @ C.T
    return {
        "pose_aa": np.concatenate([global_orient, np.reshape(body_pose, (frames, -1))], axis=1).astype(float),
        "root_trans_offset": np.asarray(pelvis, dtype=float),
        "pose_quat_global": Rotation.from_matrix(bodies.reshape(-1, 3, 3)).as_quat().reshape(frames, -1, 4),
        "beta": np.asarray(betas, dtype=float),
        "gender": "neutral",
        "fps": float(fps),
    }
