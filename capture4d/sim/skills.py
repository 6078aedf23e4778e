"""Skill tasks (supplementary Sec. 3): observations and rewards for follow, sit, climb,
lie, prone and support, as plain functions over arrays with any leading batch/time axes.

Conventions. World Z up. ``root_rot`` is the pelvis's world rotation (identity = standing,
facing +x, body-left +y); the body's front is ``root_rot @ [1, 0, 0]`` and its up
``root_rot @ [0, 0, 1]``. ``feet`` and ``hands`` are (..., 2, 3) ordered (left, right).
Targets, boxes and standing points are fixed per segment: (3,), (8, 3), (3,).

Boxes (see ``capture4d.sim.plan``) list the bottom face then the top face, each
counter-clockwise from above: corners 0-1 run along the box's long axis and 0-3 along its
short one. The object's root is the centre of the bottom face and its rotation is the yaw
that takes +x to the long axis; its front-facing direction is that long axis.

Observations are in the character's heading frame (``capture4d.sim.imitation``): root at
the origin, x along the facing direction projected on the ground. For sit, lie and prone
the paper's "3D root position, root rotation (6D), 2D front-facing direction" are read as
the *object's* root, as in InterScene (whose 3+3+6+2+24 = 38 layout this is): the
character's own root would be constant in its heading frame. Rotations in 6D are the first
two columns of the matrix, column by column.
"""

from __future__ import annotations

import numpy as np

from ..geometry import rot_z
from .imitation import heading_frame, to_heading

SKILLS = ("follow", "sit", "climb", "lie", "prone", "support")
SPEED = 1.5  # m/s, the approach speed in eqs. 9, 13, 23
CLIMB_OFFSET = 0.94  # m, climb target above the top surface (eq. 14)
STAND_HEIGHT = 0.9  # m, pelvis height above the ground when standing (r_stand, r_height)


def rot6d(rot: np.ndarray) -> np.ndarray:
    """6D rotation (..., 6): the first two columns of (..., 3, 3), column by column."""
    return np.concatenate([rot[..., :, 0], rot[..., :, 1]], -1)


def facing_xy(rot: np.ndarray) -> np.ndarray:
    """Unit horizontal facing (..., 2) of ``rot @ [1, 0, 0]``."""
    return _unit(np.asarray(rot, float)[..., :2, 0])


def waypoint_at(waypoints: np.ndarray, times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The trajectory's 2D point (..., 2) at times t (...,): linear interpolation of
    waypoints (K, 2) given at ``times`` (K,), held at both ends."""
    waypoints, t = np.asarray(waypoints, float), np.asarray(t, float)
    return np.stack([np.interp(t, times, waypoints[:, k]) for k in range(2)], -1)


def object_pose(box: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The object's root (3,) = centre of the box's bottom face, and rotation (3, 3) = the
    yaw taking +x to the box's long axis (corner 0 -> 1)."""
    box = np.asarray(box, float)
    axis = box[1, :2] - box[0, :2]
    return box[:4].mean(0), rot_z(np.arctan2(axis[1], axis[0]))


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(norm > 1e-9, v / np.maximum(norm, 1e-9), 0.0)


def _toward(root_pos: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """d*: the horizontal unit vector (..., 2) from the root towards ``goal``."""
    return _unit(np.asarray(goal, float)[..., :2] - np.asarray(root_pos, float)[..., :2])


def _dist2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return ((np.asarray(a, float) - np.asarray(b, float)) ** 2).sum(-1)


def _speed_toward(root_vel: np.ndarray, d: np.ndarray) -> np.ndarray:
    """exp(-2 (1.5 - d* . v_2d)^2), the form of eqs. 9, 13 and 23."""
    return np.exp(-2.0 * (SPEED - (d * np.asarray(root_vel, float)[..., :2]).sum(-1)) ** 2)


def _velocity_alignment(root_vel: np.ndarray, d: np.ndarray) -> np.ndarray:
    """clip(d* . v_2d / |v_2d|, 0, 1); 0 when the root does not move."""
    return np.clip((d * _unit(np.asarray(root_vel, float)[..., :2])).sum(-1), 0.0, 1.0)


def _facing(root_rot: np.ndarray, d: np.ndarray) -> np.ndarray:
    """clip(d* . f_2d, 0, 1) with f_2d the root's horizontal facing (InterScene's form)."""
    return np.clip((d * facing_xy(root_rot)).sum(-1), 0.0, 1.0)


def _alignment(root_pos: np.ndarray, head: np.ndarray, long_axis: np.ndarray) -> np.ndarray:
    """|u . e|: u the unit pelvis-to-head vector, e the object's horizontal long axis (2,)."""
    e = np.append(_unit(np.asarray(long_axis, float)[:2]), 0.0)
    return np.abs((_unit(np.asarray(head, float) - root_pos) * e).sum(-1))


def follow_observation(
    root_pos: np.ndarray, root_rot: np.ndarray, t: np.ndarray, waypoints: np.ndarray, times: np.ndarray
) -> np.ndarray:
    """g^f (..., 20): the trajectory at t, t+0.1, ..., t+0.9 s (linear interpolation), as
    2D points in the heading frame, flattened point by point (x0, y0, x1, y1, ...)."""
    yaw, _ = heading_frame(root_pos, root_rot)
    future = waypoint_at(waypoints, times, np.asarray(t, float)[..., None] + 0.1 * np.arange(10))
    offset = future - np.asarray(root_pos, float)[..., None, :2]
    c, s = np.cos(yaw)[..., None], np.sin(yaw)[..., None]
    local = np.stack([c * offset[..., 0] + s * offset[..., 1], -s * offset[..., 0] + c * offset[..., 1]], -1)
    return local.reshape(local.shape[:-2] + (20,))


def _points(root_pos, root_rot, points) -> np.ndarray:
    """World points (N, 3) in the heading frame, flattened (..., 3 N)."""
    _, transform = heading_frame(root_pos, root_rot)
    local = to_heading(np.asarray(points, float), transform)
    return local.reshape(local.shape[:-2] + (-1,))


def sit_observation(root_pos: np.ndarray, root_rot: np.ndarray, target: np.ndarray, box: np.ndarray) -> np.ndarray:
    """g^s (..., 38) in the heading frame: target (3), object root (3), object rotation 6D
    (6), object front-facing direction 2D (2), box corners (24)."""
    obj_pos, obj_rot = object_pose(box)
    _, transform = heading_frame(root_pos, root_rot)
    local_rot = transform[..., :3, :3] @ obj_rot
    return np.concatenate(
        [
            _points(root_pos, root_rot, [target, obj_pos]),
            rot6d(local_rot),
            local_rot[..., :2, 0],
            _points(root_pos, root_rot, box),
        ],
        -1,
    )


def climb_observation(root_pos: np.ndarray, root_rot: np.ndarray, target: np.ndarray, box: np.ndarray) -> np.ndarray:
    """g^m (..., 27) in the heading frame: target root position (3), box corners (24)."""
    return _points(root_pos, root_rot, np.vstack([target, box]))


def lie_observation(
    root_pos: np.ndarray, root_rot: np.ndarray, target: np.ndarray, box: np.ndarray, standing_point: np.ndarray
) -> np.ndarray:
    """g^l (..., 41) in the heading frame: the sit layout (38) then the standing point (3).
    The paper counts 38 but also lists the standing point; both are kept here."""
    return np.concatenate(
        [sit_observation(root_pos, root_rot, target, box), _points(root_pos, root_rot, [standing_point])], -1
    )


def prone_observation(root_pos: np.ndarray, root_rot: np.ndarray, target: np.ndarray, box: np.ndarray) -> np.ndarray:
    """g^p (..., 38), laid out as sit's. The paper says R^35 but lists 3+3+6+2+24 = 38
    values; every listed value is kept."""
    return sit_observation(root_pos, root_rot, target, box)


def support_observation(
    root_pos: np.ndarray, root_rot: np.ndarray, top_centre: np.ndarray, box: np.ndarray
) -> np.ndarray:
    """g (..., 27) in the heading frame: the top surface's centre (3), box corners (24)."""
    return climb_observation(root_pos, root_rot, top_centre, box)


def follow_reward(root_pos: np.ndarray, waypoint: np.ndarray) -> np.ndarray:
    """Eq. 7: r^f = exp(-2 ||x_root,2d - x^τ_t||^2), waypoint (..., 2) the trajectory at t."""
    return np.exp(-2.0 * _dist2(np.asarray(root_pos, float)[..., :2], waypoint))


def sit_reward(root_pos: np.ndarray, root_vel: np.ndarray, target: np.ndarray, obj_xy: np.ndarray) -> np.ndarray:
    """Eqs. 8-10. r_far = exp(-2 (1.5 - d* . v_2d)^2), d* the unit vector root -> object
    (2D); r_near = exp(-10 ||x_tar - x_root||^2) in 3D (the paper's "x_root,2d" against a 3D
    target is read as 3D, as in eq. 12); r = 0.7 r_near + 0.3 r_far when the object is more
    than 0.5 m away in 2D, else 0.7 r_near + 0.3 (maximum 1 at the target)."""
    far = _speed_toward(root_vel, _toward(root_pos, obj_xy))
    near = np.exp(-10.0 * _dist2(target, root_pos))
    away = _dist2(np.asarray(root_pos, float)[..., :2], obj_xy) > 0.5**2
    return 0.7 * near + 0.3 * np.where(away, far, 1.0)


def climb_reward(
    root_pos: np.ndarray, root_vel: np.ndarray, feet: np.ndarray, target: np.ndarray, obj_xy: np.ndarray
) -> np.ndarray:
    """Eqs. 11-14. r_near = exp(-10 ||x_tar - x_root||^2), r_far = exp(-2 (1.5 - d* . v_2d)^2),
    r_foot = exp(-50 ((z_tar - 0.94) - z_feet)^2) with z_feet the feet's mean height;
    r = 0.5 r_near + 0.2 r_far beyond 0.7 m (2D) from the object, else
    0.5 r_near + 0.2 + 0.3 r_foot (maximum 1)."""
    near = np.exp(-10.0 * _dist2(target, root_pos))
    far = _speed_toward(root_vel, _toward(root_pos, obj_xy))
    foot = np.exp(-50.0 * (target[2] - CLIMB_OFFSET - np.asarray(feet, float)[..., 2].mean(-1)) ** 2)
    away = _dist2(np.asarray(root_pos, float)[..., :2], obj_xy) > 0.7**2
    return 0.5 * near + np.where(away, 0.2 * far, 0.2 + 0.3 * foot)


def _approach(
    root_pos: np.ndarray, root_rot: np.ndarray, root_vel: np.ndarray, goal: np.ndarray, root_height: float
) -> np.ndarray:
    """The far reward of lie and prone (eqs. 16, 19): 0.5 r_walk + 0.2 r_vel + 0.2 r_facing
    towards ``goal`` + 0.1 exp(-10 (z_root - root_height)^2)."""
    d = _toward(root_pos, goal)
    return (
        0.5 * _speed_toward(root_vel, d)
        + 0.2 * _velocity_alignment(root_vel, d)
        + 0.2 * _facing(root_rot, d)
        + 0.1 * np.exp(-10.0 * (root_pos[..., 2] - root_height) ** 2)
    )


def lie_reward(
    root_pos: np.ndarray,
    root_rot: np.ndarray,
    root_vel: np.ndarray,
    head: np.ndarray,
    target: np.ndarray,
    standing_point: np.ndarray,
    long_axis: np.ndarray,
    stand_height: float = STAND_HEIGHT,
) -> np.ndarray:
    """Eqs. 15-17 with the paper's open terms as follows (d* = unit 2D vector root ->
    standing point s, f_2d the root's horizontal facing, e the object's long axis):
    r_walk = exp(-2 (1.5 - d* . v_2d)^2); r_vel = clip(d* . v_2d / |v_2d|, 0, 1);
    r_facing = clip(d* . f_2d, 0, 1); r_stand = exp(-10 (z_root - (s_z + 0.9))^2);
    r_pos = exp(-10 ||x_tar - x_root||^2); r_head = exp(-10 (z_head - z_tar)^2);
    r_alignment = |unit(x_head - x_root) . e|.
    r_far = 0.5 r_walk + 0.2 r_vel + 0.2 r_facing + 0.1 r_stand,
    r_near = 0.5 r_pos + 0.3 r_head + 0.2 r_alignment,
    r = 0.6 r_near + 0.4 r_far beyond 1.5 m (3D) from the target, else r_near (max 1)."""
    root_pos = np.asarray(root_pos, float)
    far = _approach(root_pos, root_rot, root_vel, standing_point, standing_point[2] + stand_height)
    near = (
        0.5 * np.exp(-10.0 * _dist2(target, root_pos))
        + 0.3 * np.exp(-10.0 * (np.asarray(head, float)[..., 2] - target[2]) ** 2)
        + 0.2 * _alignment(root_pos, head, long_axis)
    )
    return np.where(_dist2(root_pos, target) > 1.5**2, 0.6 * near + 0.4 * far, near)


def prone_reward(
    root_pos: np.ndarray,
    root_rot: np.ndarray,
    root_vel: np.ndarray,
    head: np.ndarray,
    target: np.ndarray,
    ground_z: float,
    long_axis: np.ndarray,
    stand_height: float = STAND_HEIGHT,
) -> np.ndarray:
    """Eqs. 18-20 with the paper's open terms as follows (d* = unit 2D vector root ->
    target, f the root's front root_rot @ [1, 0, 0], e the object's long axis):
    r_walk, r_vel, r_facing as for lie but towards the target;
    r_height = exp(-10 (z_root - (ground_z + 0.9))^2); r_pos = exp(-10 ||x_tar - x_root||^2);
    r_alignment = |unit(x_head - x_root) . e|; r_face_down = exp(-2 (1 - (-f_z))^2) (eq. 29's form).
    r_far = 0.5 r_walk + 0.2 r_vel + 0.2 r_facing + 0.1 r_height,
    r_near = 0.6 r_pos + 0.2 r_alignment + 0.2 r_face_down,
    r = 0.7 r_near + 0.3 r_far beyond 1.5 m (3D) from the target, else r_near (max 1)."""
    root_pos = np.asarray(root_pos, float)
    far = _approach(root_pos, root_rot, root_vel, target, ground_z + stand_height)
    front_z = np.asarray(root_rot, float)[..., 2, 0]
    near = (
        0.6 * np.exp(-10.0 * _dist2(target, root_pos))
        + 0.2 * _alignment(root_pos, head, long_axis)
        + 0.2 * np.exp(-2.0 * (1.0 + front_z) ** 2)
    )
    return np.where(_dist2(root_pos, target) > 1.5**2, 0.7 * near + 0.3 * far, near)


def support_reward(
    root_pos: np.ndarray,
    root_rot: np.ndarray,
    root_vel: np.ndarray,
    hands: np.ndarray,
    feet: np.ndarray,
    top_centre: np.ndarray,
    ground_z: float,
) -> np.ndarray:
    """Eqs. 21-30, x 2D and z heights, o the top surface's centre:
    r_f = 0.5 exp(-0.5 ||x_o - x_r||^2) + 0.5 exp(-2 (1.5 - d* . v_2d)^2);
    r_h = 0.6 exp(-20 (z_h - z_o)^2) + 0.4 exp(-5 ||x_h - x_o||^2), h the hands' mean;
    r_g = exp(-50 (z_f - z_g)^2), z_f the feet's mean height; r_t = exp(-10 ||x_fr - x_fl||^2);
    r_o = exp(-2 (1 - u_z)^2), u_z the vertical component of the root's up root_rot @ [0, 0, 1]
    (the paper's -u^b); r_z = exp(-10 (z_r - z_o)^2);
    r_s = 0.3 r_h + 0.2 r_g + 0.15 r_t + 0.2 r_o + 0.15 r_z;
    r = 0.4 r_f + 0.6 r_s beyond 1.5 m (2D) from the object, else r_s (max 1)."""
    root_pos, hands, feet = (np.asarray(a, float) for a in (root_pos, hands, feet))
    x_o, z_o = np.asarray(top_centre, float)[:2], float(top_centre[2])
    dist2 = _dist2(root_pos[..., :2], x_o)
    r_f = 0.5 * np.exp(-0.5 * dist2) + 0.5 * _speed_toward(root_vel, _toward(root_pos, x_o))
    hand = hands.mean(-2)
    r_h = 0.6 * np.exp(-20.0 * (hand[..., 2] - z_o) ** 2) + 0.4 * np.exp(-5.0 * _dist2(hand[..., :2], x_o))
    r_g = np.exp(-50.0 * (feet[..., 2].mean(-1) - ground_z) ** 2)
    r_t = np.exp(-10.0 * _dist2(feet[..., 1, :2], feet[..., 0, :2]))
    r_o = np.exp(-2.0 * (1.0 - np.asarray(root_rot, float)[..., 2, 2]) ** 2)
    r_z = np.exp(-10.0 * (root_pos[..., 2] - z_o) ** 2)
    r_s = 0.3 * r_h + 0.2 * r_g + 0.15 * r_t + 0.2 * r_o + 0.15 * r_z
    return np.where(dist2 > 1.5**2, 0.4 * r_f + 0.6 * r_s, r_s)


def _segment_object(segment: dict) -> tuple[np.ndarray, float, np.ndarray]:
    """Object xy (2,), ground height and long axis (2,) of a plan segment's box."""
    box = np.asarray(segment["box"], float)
    return box[:, :2].mean(0), float(box[:, 2].min()), box[1, :2] - box[0, :2]


def skill_reward(skill: str, state: dict, segment: dict) -> np.ndarray:
    """Per-frame skill reward (T,) of a kinematic state over a plan segment.

    ``state``: ``root`` (T, 3), ``root_rot`` (T, 3, 3), ``root_vel`` (T, 3), ``head`` (T, 3),
    ``hands`` (T, 2, 3), ``feet`` (T, 2, 3), ``time`` (T,) in seconds on the plan's clock
    (``start_s``). ``segment``: one entry of ``capture4d.sim.plan.skill_plan``.
    """
    root, rot, vel = state["root"], state["root_rot"], state["root_vel"]
    if skill == "follow":
        t = np.asarray(state["time"], float) - segment["start_s"]
        return follow_reward(root, waypoint_at(segment["waypoints"], segment["waypoint_times"], t))
    if skill not in SKILLS:
        raise ValueError(f"unknown skill {skill!r}; expected one of {SKILLS}")
    obj_xy, ground_z, long_axis = _segment_object(segment)
    target = np.asarray(segment["target"], float)
    if skill == "sit":
        return sit_reward(root, vel, target, obj_xy)
    if skill == "climb":
        return climb_reward(root, vel, state["feet"], target, obj_xy)
    if skill == "lie":
        return lie_reward(
            root, rot, vel, state["head"], target, np.asarray(segment["standing_point"], float), long_axis
        )
    if skill == "prone":
        return prone_reward(root, rot, vel, state["head"], target, ground_z, long_axis)
    return support_reward(root, rot, vel, state["hands"], state["feet"], target, ground_z)


def skill_observation(skill: str, state: dict, segment: dict) -> np.ndarray:
    """Per-frame task observation (T, D) of a kinematic state (as ``skill_reward``) over a
    plan segment: D = 20, 38, 27, 41, 38, 27 for follow, sit, climb, lie, prone, support."""
    root, rot = state["root"], state["root_rot"]
    if skill == "follow":
        t = np.asarray(state["time"], float) - segment["start_s"]
        return follow_observation(root, rot, t, segment["waypoints"], segment["waypoint_times"])
    if skill not in SKILLS:
        raise ValueError(f"unknown skill {skill!r}; expected one of {SKILLS}")
    box, target = np.asarray(segment["box"], float), np.asarray(segment["target"], float)
    if skill == "lie":
        return lie_observation(root, rot, target, box, np.asarray(segment["standing_point"], float))
    builder = {
        "sit": sit_observation,
        "climb": climb_observation,
        "prone": prone_observation,
        "support": support_observation,
    }[skill]
    return builder(root, rot, target, box)
