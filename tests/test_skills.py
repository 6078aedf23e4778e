"""Skill rewards and observations, the imitation terms and the skill plan, against values
worked out by hand from the supplementary material's equations."""

import json

import numpy as np
import pytest

from capture4d.io import InputError
from capture4d.sim import imitation, plan, skills
from capture4d.geometry import rot_z

E = np.exp


def _rot_y(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _quat_z(angle):
    return np.array([np.cos(angle / 2), 0, 0, np.sin(angle / 2)])


# ---- follow -------------------------------------------------------------------------


def test_follow_reward_and_waypoint_interpolation():
    assert skills.follow_reward(np.array([0.5, 0, 0.9]), np.array([0.0, 0])) == pytest.approx(E(-0.5))
    wp, times = np.array([[0.0, 0], [1, 0], [1, 1]]), np.array([0.0, 1, 2])
    np.testing.assert_allclose(skills.waypoint_at(wp, times, np.array([0.25, 1.5, 5.0])), [[0.25, 0], [1, 0.5], [1, 1]])


def test_follow_observation_samples_next_second_in_heading_frame():
    wp, times = np.array([[0.0, 0], [1, 0], [1, 1]]), np.array([0.0, 1, 2])
    future = 0.55 + 0.1 * np.arange(10)
    expected = np.stack([np.minimum(future, 1), np.maximum(future - 1, 0)], -1)
    obs = skills.follow_observation(np.array([0, 0, 0.9]), np.eye(3), 0.55, wp, times)
    assert obs.shape == (20,)
    np.testing.assert_allclose(obs.reshape(10, 2), expected, atol=1e-12)
    # Facing +y from (1, 0): local x = world y, local y = -(world x - 1).
    obs = skills.follow_observation(np.array([1, 0, 0.9]), rot_z(np.pi / 2), 0.55, wp, times)
    np.testing.assert_allclose(obs.reshape(10, 2), np.stack([expected[:, 1], 1 - expected[:, 0]], -1), atol=1e-12)
    batch = skills.follow_observation(
        np.zeros((4, 3)), np.broadcast_to(np.eye(3), (4, 3, 3)), np.full(4, 0.55), wp, times
    )
    assert batch.shape == (4, 20)


# ---- sit / climb ----------------------------------------------------------------------


def test_sit_reward_branches_and_maximum():
    target, obj = np.array([3.0, 0, 0.56]), np.array([3.0, 0])
    far = skills.sit_reward(np.array([0.0, 0, 0.9]), np.array([1.0, 0, 0]), target, obj)
    assert far == pytest.approx(0.7 * E(-10 * (9 + 0.34**2)) + 0.3 * E(-2 * 0.5**2))
    near = skills.sit_reward(np.array([3.0, 0.2, 0.56]), np.zeros(3), target, obj)
    assert near == pytest.approx(0.7 * E(-10 * 0.04) + 0.3)
    assert skills.sit_reward(target, np.zeros(3), target, obj) == pytest.approx(1.0)


def test_climb_reward_branches_and_maximum():
    target, obj = np.array([0.0, 0, 1.34]), np.array([0.0, 0])  # top surface at 0.40 m
    feet = np.array([[0.5, 0.1, 0.3], [0.5, -0.1, 0.3]])
    near = skills.climb_reward(np.array([0.5, 0, 1.34]), np.zeros(3), feet, target, obj)
    assert near == pytest.approx(0.5 * E(-2.5) + 0.2 + 0.3 * E(-50 * 0.1**2))
    far = skills.climb_reward(np.array([2.0, 0, 0.9]), np.array([-1.5, 0, 0]), feet, target, obj)
    assert far == pytest.approx(0.5 * E(-10 * (4 + 0.44**2)) + 0.2)
    top_feet = np.array([[0, 0.1, 0.4], [0, -0.1, 0.4]])
    assert skills.climb_reward(target, np.zeros(3), top_feet, target, obj) == pytest.approx(1.0)


# ---- lie / prone ----------------------------------------------------------------------


def test_lie_reward_branches_and_maximum():
    target, stand, axis = np.array([0.0, 0, 0.6]), np.array([0.0, -1, 0]), np.array([1.0, 0])
    root, head = np.array([0.0, -3, 0.9]), np.array([0.0, -3, 1.5])
    far = skills.lie_reward(root, rot_z(np.pi / 2), np.array([0, 1.5, 0]), head, target, stand, axis)
    near = 0.5 * E(-10 * (9 + 0.09)) + 0.3 * E(-10 * 0.9**2) + 0.2 * 0  # upright: not along the bed
    assert far == pytest.approx(0.6 * near + 0.4 * 1.0)  # walk, velocity, facing, stand height all 1
    slow = skills.lie_reward(root, np.eye(3), np.zeros(3), head, target, stand, axis)
    assert slow == pytest.approx(0.6 * near + 0.4 * (0.5 * E(-2 * 1.5**2) + 0.1))
    lying = skills.lie_reward(target, _rot_y(-np.pi / 2), np.zeros(3), np.array([-0.6, 0, 0.6]), target, stand, axis)
    assert lying == pytest.approx(1.0)
    sideways = skills.lie_reward(
        np.array([0.3, 0, 0.6]), np.eye(3), np.zeros(3), np.array([0.3, 0.6, 0.8]), target, stand, axis
    )
    assert sideways == pytest.approx(0.5 * E(-0.9) + 0.3 * E(-0.4) + 0.2 * 0)


def test_prone_reward_branches_and_maximum():
    target, axis = np.array([0.0, 0, 0.6]), np.array([1.0, 0])
    root, head = np.array([-3.0, 0, 0.9]), np.array([-3.0, 0, 1.5])
    far = skills.prone_reward(root, np.eye(3), np.array([0.5, 0.5, 0]), head, target, 0.0, axis)
    r_far = 0.5 * E(-2 * 1.0**2) + 0.2 / np.sqrt(2) + 0.2 * 1 + 0.1 * 1
    r_near = 0.6 * E(-10 * 9.09) + 0.2 * 0 + 0.2 * E(-2)
    assert far == pytest.approx(0.7 * r_near + 0.3 * r_far)
    face_down = _rot_y(np.pi / 2)  # front (+x) turned to -z
    assert face_down[:, 0] == pytest.approx([0, 0, -1])
    assert skills.prone_reward(
        target, face_down, np.zeros(3), np.array([0.6, 0, 0.6]), target, 0.0, axis
    ) == pytest.approx(1.0)
    level = skills.prone_reward(target, np.eye(3), np.zeros(3), np.array([0.6, 0, 0.6]), target, 0.0, axis)
    assert level == pytest.approx(0.6 + 0.2 + 0.2 * E(-2))


# ---- support ----------------------------------------------------------------------------


def test_support_reward_branches_and_maximum():
    top = np.array([0.0, 0, 0.75])
    hands = np.array([[3.0, 0.2, 1.0], [3.0, -0.2, 1.0]])
    feet = np.array([[3.0, 0.1, 0.05], [3.0, -0.1, 0.05]])
    far = skills.support_reward(np.array([3.0, 0, 0.9]), np.eye(3), np.array([-1.5, 0, 0]), hands, feet, top, 0.0)
    r_f = 0.5 * E(-0.5 * 9) + 0.5 * 1
    r_s = (
        0.3 * (0.6 * E(-20 * 0.25**2) + 0.4 * E(-5 * 9))
        + 0.2 * E(-50 * 0.05**2)
        + 0.15 * E(-10 * 0.2**2)
        + 0.2 * 1
        + 0.15 * E(-10 * 0.15**2)
    )
    assert far == pytest.approx(0.4 * r_f + 0.6 * r_s)
    on = np.array([[0.0, 0.2, 0.75], [0.0, -0.2, 0.75]])
    together = np.array([[0.5, 0, 0], [0.5, 0, 0]])
    assert skills.support_reward(
        np.array([0.5, 0, 0.75]), np.eye(3), np.zeros(3), on, together, top, 0.0
    ) == pytest.approx(1.0)
    tilted = skills.support_reward(np.array([0.5, 0, 0.75]), _rot_y(np.pi / 3), np.zeros(3), on, together, top, 0.0)
    assert tilted == pytest.approx(0.8 + 0.2 * E(-2 * 0.5**2))


# ---- observations ----------------------------------------------------------------------

BOX = np.array(
    [
        [0.7, 0.25, 0],
        [1.3, 0.25, 0],
        [1.3, 0.75, 0],
        [0.7, 0.75, 0],
        [0.7, 0.25, 0.46],
        [1.3, 0.25, 0.46],
        [1.3, 0.75, 0.46],
        [0.7, 0.75, 0.46],
    ]
)


def test_object_observations_are_in_the_heading_frame():
    root, rot = np.array([1.0, -1.0, 0.9]), rot_z(np.pi / 2)  # facing +y
    target = np.array([1.0, 0.5, 0.56])
    obs = skills.sit_observation(root, rot, target, BOX)
    assert obs.shape == (38,)
    np.testing.assert_allclose(obs[:3], [1.5, 0, -0.34], atol=1e-12)  # target 1.5 m ahead
    np.testing.assert_allclose(obs[3:6], [1.5, 0, -0.9], atol=1e-12)  # object root: bottom face centre
    np.testing.assert_allclose(obs[6:12], [0, -1, 0, 1, 0, 0], atol=1e-12)  # object x -> local -y
    np.testing.assert_allclose(obs[12:14], [0, -1], atol=1e-12)
    np.testing.assert_allclose(obs[14:17], [1.25, 0.3, -0.9], atol=1e-12)  # corner 0
    assert skills.climb_observation(root, rot, target, BOX).shape == (27,)
    assert skills.support_observation(root, rot, target, BOX).shape == (27,)
    assert skills.prone_observation(root, rot, target, BOX).shape == (38,)
    lie = skills.lie_observation(root, rot, target, BOX, np.array([1.0, 0.0, 0.0]))
    assert lie.shape == (41,)
    np.testing.assert_allclose(lie[-3:], [1.0, 0, -0.9], atol=1e-12)
    batch = skills.sit_observation(np.zeros((5, 3)), np.broadcast_to(np.eye(3), (5, 3, 3)), target, BOX)
    assert batch.shape == (5, 38)
    np.testing.assert_allclose(skills.rot6d(rot), [0, 1, 0, -1, 0, 0], atol=1e-12)


# ---- imitation ---------------------------------------------------------------------------


def test_heading_frame():
    yaw, transform = imitation.heading_frame(np.array([1.0, 2.0, 0.9]), rot_z(np.pi / 2) @ _rot_y(0.3))
    assert yaw == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(imitation.to_heading(np.array([[1.0, 3.0, 0.9]]), transform), [[1, 0, 0]], atol=1e-12)


def _random_bodies(rng, frames=4, links=5):
    quat = rng.normal(size=(frames, links, 4))
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    return (
        rng.normal(size=(frames, links, 3)),
        quat,
        rng.normal(size=(frames, links, 3)),
        rng.normal(size=(frames, links, 3)),
    )


def test_proprioception_is_invariant_to_turning_and_moving_the_world():
    rng = np.random.default_rng(0)
    pos, quat, vel, angvel = _random_bodies(rng)
    feats = imitation.proprioception(pos, quat, vel, angvel)
    assert feats.shape == (4, 5 * 13)
    np.testing.assert_allclose(feats.reshape(4, 5, 13)[:, 0, :3], 0, atol=1e-12)
    for angle in (0.7, 2.5, -3.0):
        rz = rot_z(angle)
        moved = imitation.proprioception(
            pos @ rz.T + [3.0, -2.0, 0.5], imitation.quat_mul(_quat_z(angle), quat), vel @ rz.T, angvel @ rz.T
        )
        np.testing.assert_allclose(moved, feats, atol=1e-9)


def test_egocentric_heightmap_turns_with_the_body():
    rng = np.random.default_rng(1)
    x = np.round(np.linspace(-3, 3, 121), 9)
    height = rng.uniform(0, 0.5, size=(121, 121)).astype(np.float32)
    height[10:20, 50:60] = np.nan
    hm = {"height": height, "x": x, "y": x, "cell_m": 0.05, "floor_z": 0.0}
    root = np.array([0.1, -0.2, 0.9])
    ahead = imitation.egocentric_heightmap(hm, root, 0.0)
    assert ahead.shape == (11, 11)
    # Row i, column j: local (x = g[j], y = g[i]), heights relative to the root.
    assert ahead[5, 8] == pytest.approx(height[56, 74] - 0.9, abs=1e-6)  # (0.7, -0.2) in world
    left = imitation.egocentric_heightmap(hm, root, np.pi / 2)
    np.testing.assert_allclose(left, np.rot90(ahead), atol=1e-6)
    both = imitation.egocentric_heightmap(hm, np.stack([root, root]), np.array([0.0, np.pi / 2]))
    np.testing.assert_allclose(both, [ahead, left], atol=1e-6)
    step = {
        "height": np.where(x[None, :] > 0.5, 0.3, np.nan) * np.ones((121, 1)),
        "x": x,
        "y": x,
        "cell_m": 0.05,
        "floor_z": 0.0,
    }
    far = imitation.egocentric_heightmap(step, np.array([2.5, 0, 1.0]), 0.0)
    np.testing.assert_allclose(far[:, :8], -0.7)  # up to x = 2.9: the step
    np.testing.assert_allclose(far[:, 8:], -1.0)  # beyond x = 3.0, off the map: the floor
    np.testing.assert_allclose(imitation.egocentric_heightmap(step, np.array([-2.0, 0, 1.0]), 0.0), -1.0)  # NaN


def test_target_states_are_in_the_simulated_root_frame_and_clamped():
    rng = np.random.default_rng(2)
    pos, quat, vel, angvel = _random_bodies(rng, frames=6)
    states = imitation.target_states(pos, quat, vel, angvel, 4, pos[4, 0], imitation.quat_to_matrix(quat[4, 0]))
    assert states.shape == (3, 5 * 13)
    np.testing.assert_allclose(states[0], imitation.proprioception(pos, quat, vel, angvel)[4], atol=1e-12)
    np.testing.assert_allclose(states[1], states[2])  # frame 6 clamps to 5
    shifted = imitation.target_states(
        pos, quat, vel, angvel, 4, pos[4, 0] - [1.0, 0, 0], imitation.quat_to_matrix(quat[4, 0])
    )
    assert not np.allclose(shifted[0, :3], 0)


def test_tracking_reward_and_jitter_penalty():
    rng = np.random.default_rng(3)
    pos, quat, vel, angvel = _random_bodies(rng, frames=3, links=2)
    ref = {"pos": pos, "quat": quat, "vel": vel, "angvel": angvel}
    np.testing.assert_allclose(imitation.tracking_reward(ref, ref), 1.0)
    np.testing.assert_allclose(imitation.tracking_reward(ref, {**ref, "quat": -quat}), 1.0)  # double cover
    turned = quat.copy()
    turned[:, 1] = imitation.quat_mul(_quat_z(0.2), quat[:, 1])
    sim = {"pos": pos + [0.1, 0, 0], "quat": turned, "vel": vel + [0, 1.0, 0], "angvel": angvel - [0, 0, 2.0]}
    expected = 0.5 * E(-100 * 0.01 / 3) + 0.3 * E(-10 * 0.2**2 / 2) + 0.1 * E(-0.1 * 1 / 3) + 0.1 * E(-0.1 * 4 / 3)
    np.testing.assert_allclose(imitation.tracking_reward(sim, ref), expected)
    actions = np.array([[0.0, 0], [1, 2], [1, 2]])
    np.testing.assert_allclose(imitation.jitter_penalty(actions), [0, 5, 0])
    np.testing.assert_allclose(imitation.imitation_reward(sim, ref, actions), expected - np.array([0, 5, 0]))


# ---- plan ------------------------------------------------------------------------------


def _scene(*objects):
    """A 4 x 4 m height map (0.05 m cells centred on odd multiples of 0.025) with boxes
    (x0, x1, y0, y1, height) on a floor at 0."""
    c = 0.025 + 0.05 * np.arange(-40, 40)
    gx, gy = np.meshgrid(c, c, indexing="xy")
    height = np.zeros_like(gx, dtype=np.float32)
    for x0, x1, y0, y1, h in objects:
        height[(gx > x0) & (gx < x1) & (gy > y0) & (gy < y1)] = h
    return {
        "height": height,
        "x": c.astype(np.float32),
        "y": c.astype(np.float32),
        "cell_m": np.float32(0.05),
        "floor_z": np.float32(0.0),
    }


def _walk(start, stop, z0, z1, frames=60):
    """Root (T, 3) moving from start to stop (2D) then from height z0 to z1, and feet below it."""
    s = np.linspace(0, 1, frames)[:, None]
    root = np.concatenate(
        [
            np.hstack([start + s * (np.subtract(stop, start)), np.full((frames, 1), z0)]),
            np.hstack([np.tile(stop, (frames, 1)), z0 + s * (z1 - z0)]),
        ]
    )
    feet = np.stack([root + [0, 0.1, 0], root + [0, -0.1, 0]], 1)
    feet[..., 2] = 0.05
    return root, feet


def test_plan_sit_recovers_the_seat():
    hm = _scene((0.7, 1.3, 0.25, 0.75, 0.46), (-1.5, -0.5, -1.5, -0.5, 0.8))
    root, feet = _walk([-1.0, 0.5], [1.0, 0.5], 0.93, 0.56)
    (follow, sit) = plan.skill_plan([[0, 59, "follow"], [60, 119, "sit"]], root, feet, hm, 30.0)
    json.dumps([follow, sit])
    assert sit["start_s"] == pytest.approx(2.0) and sit["end_s"] == pytest.approx(119 / 30)
    np.testing.assert_allclose(sit["box"], BOX, atol=0.05)
    np.testing.assert_allclose(sit["top_centre"], [1.0, 0.5, 0.46], atol=1e-6)
    np.testing.assert_allclose(sit["target"], [1.0, 0.5, 0.56], atol=1e-6)
    assert follow["waypoint_times"][:3] == [0.0, 0.1, 0.2] and follow["waypoint_times"][-1] == pytest.approx(1.9)
    np.testing.assert_allclose(follow["waypoints"][10], [-1 + 2 * 30 / 59, 0.5])
    assert "box" not in follow


def test_plan_climb_lie_prone_support():
    hm = _scene((-0.5, 0.5, -0.5, 0.5, 0.4))
    root, feet = _walk([-1.5, 0.0], [0.0, 0.0], 0.93, 1.34)
    feet[60:, :, 2] = np.linspace(0.05, 0.45, 60)[:, None]
    (climb,) = plan.skill_plan([[0, 119, "climb"]], root, feet, hm, 30.0)
    np.testing.assert_allclose(climb["target"], [0, 0, 0.4 + 0.94], atol=1e-6)
    np.testing.assert_allclose(np.min(climb["box"], 0), [-0.5, -0.5, 0], atol=1e-6)
    np.testing.assert_allclose(np.max(climb["box"], 0), [0.5, 0.5, 0.4], atol=1e-6)

    bed = _scene((-1.0, 1.0, -0.45, 0.45, 0.5))
    root, feet = _walk([0.0, -1.8], [0.2, 0.0], 0.93, 0.6)
    lie, prone = plan.skill_plan([[0, 119, "lie"], [0, 119, "prone"]], root, feet, bed, 30.0)
    for entry in (lie, prone):
        np.testing.assert_allclose(entry["target"], [0, 0, 0.6], atol=1e-6)
        np.testing.assert_allclose(entry["standing_point"], [0, -0.75, 0], atol=1e-6)  # the side walked in from
        box = np.array(entry["box"])
        assert np.linalg.norm(box[1] - box[0]) == pytest.approx(2.0) and abs(box[1, 1] - box[0, 1]) < 1e-9

    table = _scene((-0.6, 0.6, 0.6, 1.4, 0.75), (-0.5, 0.5, -1.0, -0.6, 1.1))  # a cupboard behind
    root = np.tile([0.0, 0.2, 0.95], (30, 1))
    feet = np.stack([root + [-0.1, 0, 0], root + [0.1, 0, 0]], 1)  # left at -x: facing +y
    (support,) = plan.skill_plan([[0, 29, "support"]], root, feet, table, 30.0)
    np.testing.assert_allclose(support["target"], [0, 1.0, 0.75], atol=1e-6)


def test_plan_rotated_object_and_missing_object():
    c = 0.025 + 0.05 * np.arange(-40, 40)
    gx, gy = np.meshgrid(c, c, indexing="xy")
    u = gx * np.cos(0.5) + gy * np.sin(0.5)
    v = -gx * np.sin(0.5) + gy * np.cos(0.5)
    hm = _scene()
    hm["height"] = np.where((np.abs(u) < 0.8) & (np.abs(v) < 0.4), 0.45, 0.0).astype(np.float32)
    root, feet = _walk([0.0, -1.5], [0.0, 0.0], 0.93, 0.55)
    (sit,) = plan.skill_plan([[0, 119, "sit"]], root, feet, hm, 30.0)
    box = np.array(sit["box"])
    axis = box[1, :2] - box[0, :2]
    assert abs(abs(np.arctan2(axis[1], axis[0])) - 0.5) < np.radians(2)
    assert np.linalg.norm(axis) == pytest.approx(1.6, abs=0.05)
    np.testing.assert_allclose(sit["top_centre"], [0, 0, 0.45], atol=0.03)
    with pytest.raises(InputError, match=r"skill segment 0 \[0, 119, sit\]"):
        plan.skill_plan([[0, 119, "sit"]], root, feet, _scene(), 30.0)
    with pytest.raises(InputError, match="support"):
        plan.skill_plan([[0, 119, "support"]], root, feet, _scene(), 30.0)


def test_skill_reward_and_observation_dispatch():
    hm = _scene((0.7, 1.3, 0.25, 0.75, 0.46))
    root, feet = _walk([-1.0, 0.5], [1.0, 0.5], 0.93, 0.56)
    segments = plan.skill_plan([[0, 59, "follow"], [60, 119, "sit"]], root, feet, hm, 30.0)
    n = len(root)
    state = {
        "root": root,
        "root_rot": np.broadcast_to(np.eye(3), (n, 3, 3)),
        "root_vel": np.gradient(root, 1 / 30, axis=0),
        "head": root + [0, 0, 0.6],
        "hands": feet + [0, 0, 0.8],
        "feet": feet,
        "time": np.arange(n) / 30,
    }
    follow = skills.skill_reward("follow", state, segments[0])
    np.testing.assert_allclose(follow[:58], 1.0, atol=1e-6)  # on its own path up to the last waypoint (1.9 s)
    sit = skills.skill_reward("sit", state, segments[1])
    assert sit[-1] == pytest.approx(1.0) and sit.shape == (n,)
    for seg in segments:
        obs = skills.skill_observation(seg["skill"], state, seg)
        assert obs.shape == (n, {"follow": 20, "sit": 38}[seg["skill"]])
    for skill in ("climb", "lie", "prone", "support"):
        seg = {**segments[1], "skill": skill, "standing_point": [1.0, 0.0, 0.0]}
        assert skills.skill_reward(skill, state, seg).shape == (n,)
        assert skills.skill_observation(skill, state, seg).shape[0] == n
