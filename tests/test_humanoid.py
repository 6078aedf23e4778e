import mujoco
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.body.skeleton import SMPL_JOINTS
from capture4d.demo.capture import demo_motion
from capture4d.demo.room import build_room
from capture4d.sim.humanoid import BODY_ORDER, HINGES, C, humanoid_mjcf
from capture4d.sim.motion import amass_motion, phc_motion, qpos_to_smpl, smpl_to_qpos
from capture4d.settings import Humanoid, defaults

HUMANOID = defaults(Humanoid)

FEET = ("left_ankle", "left_foot", "right_ankle", "right_foot")


@pytest.fixture(scope="module")
def demo():
    """The whole demo motion (walk, sit, climb) on a shaped stand-in, and its humanoid."""
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    betas = torch.tensor([0.5, -0.3, 0.4, 0, 0.2, 0, 0, 0, 0, 0], dtype=torch.float64)
    shaped = (model.v_template + torch.einsum("vck,k->vc", model.shapedirs, betas)).numpy()
    _, motion = demo_motion(model, betas, build_room(0), 30.0)
    with torch.no_grad():
        out = model(
            *(torch.as_tensor(motion[k]) for k in ("global_orient", "body_pose")),
            betas,
            torch.as_tensor(motion["transl"]),
        )
    xml = humanoid_mjcf(model, betas.numpy(), HUMANOID.kp, HUMANOID.kd)
    return {
        "motion": motion,
        "betas": betas.numpy(),
        "xml": xml,
        "sole": (shaped @ C.T)[:, 2].min(),
        **{k: v.numpy() for k, v in out.items()},
    }


def _lowest(mj, data, geoms):
    """The lowest world point of each box, capsule or sphere geom."""
    low = []
    for g in geoms:
        size, z, up = mj.geom_size[g], data.geom_xpos[g, 2], data.geom_xmat[g].reshape(3, 3)[2]
        if mj.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            low.append(z - np.abs(up) @ size)
        elif mj.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            low.append(z - abs(up[2]) * size[1] - size[0])
        else:
            low.append(z - size[0])
    return np.array(low)


def test_model_loads_with_the_smpl_tree(demo, tmp_path):
    mj = mujoco.MjModel.from_xml_string(demo["xml"])
    path = tmp_path / "humanoid.xml"
    path.write_text(demo["xml"])
    assert mujoco.MjModel.from_xml_path(str(path)).nq == mj.nq == 7 + 69
    assert (mj.nv, mj.nu, mj.njnt) == (6 + 69, 69, 1 + 69)
    assert [mj.body(i).name for i in range(1, mj.nbody)] == [SMPL_JOINTS[j] for j in BODY_ORDER]
    assert [mj.actuator(i).name for i in range(mj.nu)] == [mj.joint(i).name for i in range(1, mj.njnt)] == list(HINGES)
    assert all(mj.actuator(i).trnid[0] == i + 1 for i in range(mj.nu))
    np.testing.assert_allclose(mj.actuator_biasprm[:, 1:3], np.tile([-1000.0, -50.0], (mj.nu, 1)))  # -kp, -kd
    assert mj.actuator_ctrllimited.all() and mj.jnt_limited[1:].all()
    assert np.all(mj.geom_contype == 1) and np.all(mj.geom_conaffinity == 1)
    assert 50 < mj.body_subtreemass[1] < 90  # kg


def test_kinematics_match_smpl(demo):
    mj = mujoco.MjModel.from_xml_string(demo["xml"])
    data = mujoco.MjData(mj)
    frames = slice(0, None, 5)
    m = demo["motion"]
    qpos = smpl_to_qpos(m["global_orient"][frames], m["body_pose"][frames], demo["joints"][frames, 0])
    phc = phc_motion(
        m["global_orient"][frames],
        m["body_pose"][frames],
        demo["joints"][frames, 0],
        demo["betas"],
        demo["joint_rotations"][frames],
        30.0,
    )
    for t, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(mj, data)
        np.testing.assert_allclose(data.xpos[1:], demo["joints"][frames][t, list(BODY_ORDER)], atol=1e-6)
        quat = phc["pose_quat_global"][t][:, [3, 0, 1, 2]]  # x, y, z, w -> MuJoCo's w, x, y, z
        np.testing.assert_allclose(np.abs(np.sum(quat * data.xquat[1:], axis=1)), 1.0, atol=1e-9)


def test_qpos_round_trip(demo):
    m = demo["motion"]
    qpos = smpl_to_qpos(m["global_orient"], m["body_pose"], demo["joints"][:, 0])
    global_orient, body_pose, pelvis = qpos_to_smpl(qpos)
    np.testing.assert_allclose(global_orient, m["global_orient"], atol=1e-9)
    np.testing.assert_allclose(body_pose, m["body_pose"], atol=1e-9)
    np.testing.assert_allclose(pelvis, demo["joints"][:, 0], atol=1e-12)
    # Hinge angles follow the motion without flips, sitting and climbing included.
    assert np.abs(np.diff(qpos[:, 7:], axis=0)).max() < 0.5
    # And qpos -> SMPL -> qpos, for random angles away from gimbal lock (middle angle < 90 degrees).
    rng = np.random.default_rng(0)
    angles = rng.uniform(-3.0, 3.0, (20, 23, 3))
    angles[..., 1] = rng.uniform(-1.4, 1.4, (20, 23))
    root = Rotation.random(20, random_state=1).as_quat(canonical=True, scalar_first=True)
    qpos = np.concatenate([rng.normal(size=(20, 3)), root, angles.reshape(20, -1)], axis=1)
    np.testing.assert_allclose(smpl_to_qpos(*qpos_to_smpl(qpos)), qpos, atol=1e-9)


def test_amass_and_phc_clips(demo):
    m = demo["motion"]
    frames = len(m["transl"])
    amass = amass_motion(m["global_orient"], m["body_pose"], m["transl"], demo["betas"], 30)
    assert set(amass) == {"poses", "trans", "betas", "gender", "mocap_framerate"}
    assert amass["poses"].shape == (frames, 72) and amass["trans"].shape == (frames, 3)
    assert amass["betas"].shape == (10,) and amass["mocap_framerate"] == 30.0
    phc = phc_motion(
        m["global_orient"], m["body_pose"], demo["joints"][:, 0], demo["betas"], demo["joint_rotations"], 30
    )
    assert set(phc) == {"pose_aa", "root_trans_offset", "pose_quat_global", "beta", "gender", "fps"}
    assert phc["pose_quat_global"].shape == (frames, 24, 4)
    np.testing.assert_array_equal(phc["root_trans_offset"], demo["joints"][:, 0])  # the root body, as PHC
    for pose in (amass["poses"], phc["pose_aa"]):
        np.testing.assert_array_equal(pose[:, :3], m["global_orient"])
        np.testing.assert_array_equal(pose[:, 3:].reshape(frames, 23, 3), m["body_pose"])
    # C is PHC's upright-start rotation; the zero pose has identity body rotations.
    np.testing.assert_allclose(C, Rotation.from_quat([0.5, 0.5, 0.5, 0.5]).as_matrix(), atol=1e-12)
    upright = Rotation.from_matrix(C).as_rotvec()[None]  # SMPL's zero pose, standing in the Z-up world
    zero = phc_motion(upright, np.zeros((1, 23, 3)), np.zeros((1, 3)), demo["betas"], np.tile(C, (1, 24, 1, 1)), 30)
    np.testing.assert_allclose(np.abs(zero["pose_quat_global"][..., 3]), 1.0, atol=1e-12)


def test_zero_pose_stands_on_its_soles(demo):
    mj = mujoco.MjModel.from_xml_string(demo["xml"])
    data = mujoco.MjData(mj)
    mujoco.mj_kinematics(mj, data)
    lowest = _lowest(mj, data, range(mj.ngeom))
    assert abs(lowest.min() - demo["sole"]) < 0.02
    assert {mj.geom(int(g)).name for g in np.flatnonzero(lowest < lowest.min() + 1e-6)} <= set(FEET)


def test_pd_standing_on_a_floor(demo):
    spec = mujoco.MjSpec.from_string(demo["xml"])
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
    mj = spec.compile()
    data = mujoco.MjData(mj)
    body_geoms = np.flatnonzero(mj.geom_bodyid > 0)
    mujoco.mj_kinematics(mj, data)
    data.qpos[2] -= _lowest(mj, data, body_geoms).min() - 0.01  # dropped from 1 cm, standing
    height = data.qpos[2]
    data.ctrl[:] = 0.0  # hold the zero pose
    for _ in range(round(1.0 / mj.opt.timestep)):
        mujoco.mj_step(mj, data)
    assert np.all(np.isfinite(data.qpos)) and np.abs(data.qvel).max() < 1.0
    feet = _lowest(mj, data, [mj.geom(name).id for name in FEET])
    assert np.all(np.abs(feet) < 0.02)
    assert abs(data.qpos[2] - height) < 0.03 and data.xmat[1][8] > 0.99  # still upright
