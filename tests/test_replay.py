import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.demo.capture import demo_motion
from capture4d.demo.room import build_room
from capture4d.sim import imitation
from capture4d.sim.humanoid import humanoid_mjcf
from capture4d.sim.motion import smpl_to_qpos
from capture4d.sim.plan import skill_plan
from capture4d.sim.replay import ReplayEnv, angular_velocity, foot_sliding_m, segment_rewards
from capture4d.sim.scene import scene_mjcf
from capture4d.settings import Humanoid, ReplaySim, defaults

HUMANOID, REPLAY = defaults(Humanoid), defaults(ReplaySim)

FPS = 30.0


@pytest.fixture(scope="module")
def replayed(tmp_path_factory):
    """The demo script's first 7 s (stand, walk, sit, stand up) on the stand-in, replayed
    in the demo room whose boxes are exact convex colliders."""
    folder = tmp_path_factory.mktemp("replay")
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    betas = torch.zeros(10, dtype=torch.float64)
    room = build_room(0)
    plan, motion = demo_motion(model, betas, room, FPS)
    frames = slice(0, int(7 * FPS))
    clip = {k: torch.as_tensor(motion[k][frames]) for k in ("global_orient", "body_pose", "transl")}
    with torch.no_grad():
        joints = model(clip["global_orient"], clip["body_pose"], betas, clip["transl"])["joints"].numpy()
    qpos = smpl_to_qpos(clip["global_orient"].numpy(), clip["body_pose"].numpy(), joints[:, 0])
    (folder / "humanoid.xml").write_text(humanoid_mjcf(model, betas.numpy(), HUMANOID.kp, HUMANOID.kd))
    boxes = [
        np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        for obj in room.objects
        for lo, hi in obj.boxes
    ]
    (folder / "scene.xml").write_text(scene_mjcf([(b, None) for b in boxes], name="room"))
    env = ReplayEnv(folder / "humanoid.xml", folder / "scene.xml", REPLAY.contact_margin_m)
    sit = [[int(a * FPS), int(b * FPS) - 1, "sit"] for a, b, label in plan.phases if label == "sit"]
    cells = np.arange(0.0, 6.0, 0.05)
    heightmap = {"height": np.zeros((100, 120)), "x": cells, "y": cells[:100], "cell_m": 0.05, "floor_z": 0.0}
    seat_lo, seat_hi = room.chair_seat
    inside = np.ix_(
        (cells[:100] >= seat_lo[1]) & (cells[:100] <= seat_hi[1]), (cells >= seat_lo[0]) & (cells <= seat_hi[0])
    )
    heightmap["height"][inside] = seat_hi[2]
    feet = joints[:, [10, 11]]
    return (
        env,
        qpos,
        env.replay(qpos, FPS, REPLAY.touch_m),
        skill_plan(sit, joints[:, 0], feet, heightmap, FPS),
        heightmap,
    )


def test_the_world_loads_with_the_humanoid_in_smpl_order(replayed):
    env, qpos, states, *_ = replayed
    assert env.model.nq == 76 and env.model.nu == 69
    assert states["pos"].shape == (len(qpos), 24, 3) and states["quat"].shape == (len(qpos), 24, 4)
    np.testing.assert_allclose(states["pos"][:, 0], qpos[:, :3], atol=1e-9)  # the pelvis is the free root


def test_tracking_reward_is_its_maximum_against_itself_and_lower_when_perturbed(replayed):
    env, qpos, states, *_ = replayed
    np.testing.assert_allclose(imitation.tracking_reward(states, states), sum(imitation.TRACK_WEIGHTS.values()))
    noisy = qpos.copy()
    noisy[:, 7:] += np.random.default_rng(0).normal(0, 0.1, noisy[:, 7:].shape)
    perturbed = env.replay(noisy, FPS, REPLAY.touch_m)
    reward = imitation.tracking_reward(perturbed, states)
    assert (reward < 0.95).all() and (reward > 0.2).all()


def test_feet_touch_and_do_not_sink_or_slide_when_standing(replayed):
    _, _, states, _, heightmap = replayed
    standing = slice(0, 10)  # the first 0.33 s stand still on the floor
    assert states["foot_contact"][standing].all()
    assert states["penetration_m"][standing].max() < 0.01
    assert np.median(states["penetration_m"]) < 0.01
    still = {k: v[standing] for k, v in states.items()}
    assert foot_sliding_m(still, heightmap) < 1e-6
    assert 0 < foot_sliding_m(states, heightmap) < 0.005  # the IK's planted feet do not skate


def test_the_sit_reward_is_near_its_maximum_while_seated(replayed):
    """The paper's target is 10 cm above the seat's top centre, the stand-in's pelvis 17 cm
    above it, 2 cm behind the centre: r_near = exp(-10 * 0.0753^2) = 0.945, r = 0.96."""
    _, _, states, plan, _ = replayed
    (seated,) = segment_rewards(states, plan, FPS)
    assert seated["skill"] == "sit" and 0.85 < seated["mean"] and seated["max"] <= 1.0
    (walking,) = segment_rewards(states, [{**plan[0], "start": 20, "end": 60}], FPS)
    assert walking["max"] < 0.6


def test_angular_velocity_of_a_steady_turn():
    turn = Rotation.from_rotvec(np.outer(np.arange(10) / FPS, [0, 0, 2.0]))  # 2 rad/s about z
    quat = turn.as_quat(scalar_first=True)[:, None]
    np.testing.assert_allclose(angular_velocity(quat, FPS)[:, 0], np.tile([0, 0, 2.0], (10, 1)), atol=1e-9)
