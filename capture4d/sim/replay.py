"""A MuJoCo environment that replays an exported clip kinematically in its scene.

The exported humanoid (``humanoid.xml``) is attached to the exported scene colliders
(``scene.xml``); each frame's ``qpos`` is set, forward kinematics and collision
detection run, and the environment records every body's world state, how deep the body
sinks into the scene, and which feet touch it. The imitation and skill rewards of
``capture4d.sim`` are then computed on those states, as a policy's would be.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..body.skeleton import JOINT_INDEX, SMPL_JOINTS
from . import imitation
from .imitation import surface_height
from .humanoid import BODY_ORDER
from .skills import skill_reward

FEET = (("left_ankle", "left_foot"), ("right_ankle", "right_foot"))


def angular_velocity(quat: np.ndarray, fps: float) -> np.ndarray:
    """World angular velocities (T, L, 3) of unit quaternions (T, L, 4, w first) by central differences."""
    q = np.concatenate([quat[:1], quat, quat[-1:]])
    rel = imitation.quat_mul(q[2:], q[:-2] * [1, -1, -1, -1])  # q_{t+1} q_{t-1}^*
    rel *= np.where(rel[..., :1] < 0, -1.0, 1.0)
    angle = 2 * np.arctan2(np.linalg.norm(rel[..., 1:], axis=-1), rel[..., 0])
    axis = rel[..., 1:] / np.maximum(np.linalg.norm(rel[..., 1:], axis=-1, keepdims=True), 1e-12)
    span = np.full(len(quat), 2.0 / fps)
    span[[0, -1]] = 1.0 / fps
    return axis * (angle / span[:, None])[..., None]


class ReplayEnv:
    """The humanoid in its scene. ``contact_margin_m``: collisions are reported up to this
    far apart, so a foot hovering within it counts as touching."""

    def __init__(self, humanoid_xml: str, scene_xml: str, contact_margin_m: float):
        world = mujoco.MjSpec.from_file(str(humanoid_xml))  # its options (time step, integrator) hold
        world.attach(mujoco.MjSpec.from_file(str(scene_xml)), frame=world.worldbody.add_frame(), prefix="scene/")
        self.model = world.compile()
        self.data = mujoco.MjData(self.model)
        # Bodies in SMPL joint order, so states line up with the SMPL fit.
        self.bodies = np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name) for name in SMPL_JOINTS])
        geom_body = self.model.geom_bodyid
        self.human_geom = np.isin(geom_body, self.bodies)
        self.model.geom_margin[~self.human_geom] = contact_margin_m
        self.foot_geoms = [
            np.flatnonzero(np.isin(geom_body, self.bodies[[JOINT_INDEX[j] for j in joints]])) for joints in FEET
        ]
        if self.model.nq != 7 + 3 * (len(BODY_ORDER) - 1):
            raise ValueError(
                f"{humanoid_xml}: expected a free root and {3 * (len(BODY_ORDER) - 1)} hinges, "
                f"the model has nq = {self.model.nq}"
            )

    def replay(self, qpos: np.ndarray, fps: float, touch_m: float) -> dict[str, np.ndarray]:
        """Per frame: body ``pos`` (T, 24, 3), ``quat`` (T, 24, 4), ``vel``, ``angvel``
        (finite differences), ``penetration_m`` (T,) the deepest humanoid-scene overlap,
        ``foot_contact`` (T, 2) left/right foot within ``touch_m`` of the scene."""
        m, d = self.model, self.data
        frames = len(qpos)
        pos, quat = np.empty((frames, len(self.bodies), 3)), np.empty((frames, len(self.bodies), 4))
        penetration, touching = np.zeros(frames), np.zeros((frames, 2), bool)
        for t in range(frames):
            d.qpos[:] = qpos[t]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_collision(m, d)
            pos[t], quat[t] = d.xpos[self.bodies], d.xquat[self.bodies]
            if d.ncon == 0:
                continue
            geoms = d.contact.geom[: d.ncon]
            dist = d.contact.dist[: d.ncon]
            against_scene = self.human_geom[geoms[:, 0]] != self.human_geom[geoms[:, 1]]
            if against_scene.any():
                penetration[t] = max(0.0, -dist[against_scene].min())
            for side, ids in enumerate(self.foot_geoms):
                foot = against_scene & np.isin(geoms, ids).any(1)
                touching[t, side] = bool((dist[foot] < touch_m).any())
        vel = np.asarray(np.gradient(pos, 1.0 / fps, axis=0)) if frames > 1 else np.zeros_like(pos)
        return {
            "pos": pos,
            "quat": quat,
            "vel": vel,
            "angvel": angular_velocity(quat, fps),
            "penetration_m": penetration,
            "foot_contact": touching,
        }


def skill_state(states: dict, fps: float) -> dict[str, np.ndarray]:
    """The kinematic state ``capture4d.sim.skills.skill_reward`` reads, from replayed bodies."""
    pos = states["pos"]
    root_quat = states["quat"][:, JOINT_INDEX["pelvis"]]
    side = lambda a, b: np.stack([pos[:, JOINT_INDEX[a]], pos[:, JOINT_INDEX[b]]], 1)  # noqa: E731
    return {
        "root": pos[:, 0],
        "root_rot": imitation.quat_to_matrix(root_quat),
        "root_vel": states["vel"][:, 0],
        "head": pos[:, JOINT_INDEX["head"]],
        "hands": side("left_hand", "right_hand"),
        "feet": side("left_foot", "right_foot"),
        "time": np.arange(len(pos)) / fps,
    }


def segment_rewards(states: dict, plan: list[dict], fps: float) -> list[dict]:
    """Each plan segment's skill reward over its own frames: per frame, mean and max."""
    state = skill_state(states, fps)
    out = []
    for segment in plan:
        frames = slice(segment["start"], segment["end"] + 1)
        reward = skill_reward(segment["skill"], {k: v[frames] for k, v in state.items()}, segment)
        out.append(
            {
                "skill": segment["skill"],
                "start": segment["start"],
                "end": segment["end"],
                "reward": reward,
                "mean": float(reward.mean()),
                "max": float(reward.max()),
            }
        )
    return out


def foot_sliding_m(states: dict, heightmap: dict, band_m: float = 0.02) -> float:
    """Foot skating: the mean ground-plane displacement per frame of the ankle and toe
    joints over the frames where the joint is planted now and the frame before. Planted:
    within ``band_m`` of its own standing height above the surface under it (its 5th
    percentile over the clip), so a rolling foot's lifted heel does not count."""
    points = states["pos"][:, [JOINT_INDEX[j] for joints in FEET for j in joints]]  # (T, 4, 3)
    height = points[..., 2] - surface_height(heightmap, points[..., 0], points[..., 1])
    planted = height < np.percentile(height, 5, axis=0) + band_m
    held = planted[1:] & planted[:-1]
    step = np.linalg.norm(np.diff(points[..., :2], axis=0), axis=-1)
    return float(step[held].mean()) if held.any() else 0.0
