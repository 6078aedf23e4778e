import pickle
import sys
import types

import numpy as np
import pytest
import torch

from capture4d.body.lbs import BodyModel, axis_angle_to_matrix
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.body.skeleton import KEYPOINTS, SMPL_JOINTS, SMPL_PARENTS
from capture4d.body.standin import build_standin, rest_joints
from capture4d.io import InputError


@pytest.fixture(scope="module")
def model():
    return BodyModel(load_body_model(STANDIN), dtype=torch.float64)


def _zeros(frames=2):
    return (
        torch.zeros(frames, 3, dtype=torch.float64),
        torch.zeros(frames, 23, 3, dtype=torch.float64),
        torch.zeros(10, dtype=torch.float64),
        torch.zeros(frames, 3, dtype=torch.float64),
    )


def test_standin_has_smpl_layout():
    arrays = build_standin()
    n = len(arrays["v_template"])
    assert arrays["shapedirs"].shape == (n, 3, 10)
    assert arrays["posedirs"].shape == (n, 3, 207)
    assert arrays["J_regressor"].shape == (24, n)
    assert arrays["weights"].shape == (n, 24)
    np.testing.assert_allclose(arrays["weights"].sum(1), 1.0)
    np.testing.assert_allclose(arrays["J_regressor"].sum(1), 1.0)
    assert arrays["f"].max() == n - 1
    parents = [int(p) if p < 24 else -1 for p in arrays["kintree_table"][0]]
    assert tuple(parents) == SMPL_PARENTS


def test_standin_is_deterministic_and_adult_sized():
    a, b = build_standin(), build_standin()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    height = a["v_template"][:, 1].max() - a["v_template"][:, 1].min()
    assert 1.6 < height < 1.85
    # Canonical frame: Y up, facing +Z, +X on the body's left.
    joints = rest_joints()
    assert joints[SMPL_JOINTS.index("head"), 1] > joints[0, 1] > joints[SMPL_JOINTS.index("left_ankle"), 1]
    assert joints[SMPL_JOINTS.index("left_shoulder"), 0] > 0 > joints[SMPL_JOINTS.index("right_shoulder"), 0]
    assert joints[SMPL_JOINTS.index("left_foot"), 2] > joints[SMPL_JOINTS.index("left_ankle"), 2]


def test_regressor_reproduces_rest_joints():
    arrays = build_standin()
    np.testing.assert_allclose(arrays["J_regressor"] @ arrays["v_template"], rest_joints(), atol=1e-12)


def test_rest_pose_reproduces_template(model):
    out = model(*_zeros())
    np.testing.assert_allclose(out["vertices"][1].numpy(), model.v_template.numpy(), atol=1e-12)
    np.testing.assert_allclose(out["joints"][0].numpy(), rest_joints(), atol=1e-12)


def test_root_rotation_rotates_everything_about_the_root(model):
    go, bp, betas, tr = _zeros(1)
    go[0] = torch.tensor([0.3, -1.1, 0.4], dtype=torch.float64)
    rot = axis_angle_to_matrix(go[0]).numpy()
    out = model(go, bp, betas, tr)
    root = rest_joints()[0]
    expected = (model.v_template.numpy() - root) @ rot.T + root
    np.testing.assert_allclose(out["vertices"][0].numpy(), expected, atol=1e-10)


def test_translation_moves_pelvis_to_rest_root_plus_transl(model):
    go, bp, betas, tr = _zeros(1)
    tr[0] = torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64)
    out = model(go, bp, betas, tr)
    np.testing.assert_allclose(out["joints"][0, 0].numpy(), rest_joints()[0] + [1, 2, 3], atol=1e-12)


def test_shape_changes_bone_lengths(model):
    def bone(betas, a, b):
        j = model.rest_joints(betas)
        return torch.linalg.norm(j[SMPL_JOINTS.index(a)] - j[SMPL_JOINTS.index(b)]).item()

    zero = torch.zeros(10, dtype=torch.float64)
    tall = zero.clone()
    tall[0] = 2.0
    long_legs = zero.clone()
    long_legs[2] = 2.0
    assert bone(tall, "left_knee", "left_hip") > bone(zero, "left_knee", "left_hip") * 1.05
    assert bone(long_legs, "left_ankle", "left_knee") > bone(zero, "left_ankle", "left_knee") + 0.05
    assert bone(long_legs, "left_shoulder", "left_elbow") == pytest.approx(bone(zero, "left_shoulder", "left_elbow"))


def test_knee_bend_moves_only_the_leg_below(model):
    go, bp, betas, tr = _zeros(1)
    knee = SMPL_JOINTS.index("left_knee")
    bp[0, knee - 1] = torch.tensor([1.2, 0.0, 0.0], dtype=torch.float64)
    out = model(go, bp, betas, tr)["joints"][0].numpy()
    rest = rest_joints()
    moved = np.linalg.norm(out - rest, axis=1) > 1e-9
    below = {SMPL_JOINTS.index(n) for n in ("left_ankle", "left_foot")}
    assert set(np.where(moved)[0]) == below
    np.testing.assert_allclose(np.linalg.norm(out[7] - out[4]), np.linalg.norm(rest[7] - rest[4]))


def test_axis_angle_matches_scipy_and_is_smooth_at_zero():
    from scipy.spatial.transform import Rotation

    aa = torch.tensor([[0.0, 0.0, 0.0], [1e-9, 0, 0], [0.5, -0.2, 2.5]], dtype=torch.float64, requires_grad=True)
    mats = axis_angle_to_matrix(aa)
    np.testing.assert_allclose(mats.detach().numpy(), Rotation.from_rotvec(aa.detach().numpy()).as_matrix(), atol=1e-12)
    mats.sum().backward()
    assert torch.isfinite(aa.grad).all()


def test_keypoints_and_feet_come_from_the_vertex_map(model):
    out = model(*_zeros(1))
    keypoints = model.keypoints(out["vertices"], out["joints"])[0].numpy()
    assert keypoints.shape == (len(KEYPOINTS), 3)
    assert keypoints[0, 2] > keypoints[3, 2]  # nose in front of the left ear (+Z is forward)
    assert keypoints[1, 0] > 0 > keypoints[2, 0]  # left eye on the left
    k = {name: keypoints[i] for i, name in enumerate(KEYPOINTS)}
    soles = model.v_template[:, 1].min().item()
    for side, outward in (("left", 1), ("right", -1)):
        big, small, heel = k[f"{side}_big_toe"], k[f"{side}_small_toe"], k[f"{side}_heel"]
        assert max(big[1], small[1], heel[1]) < soles + 0.02  # on the sole
        assert big[2] > k[f"{side}_ankle"][2] + 0.1 and big[2] > heel[2] + 0.15  # toes ahead of the ankle and heel
        assert outward * (small[0] - big[0]) > 0.01  # the small toe on the outside
    feet = model.feet(out["vertices"])[0].numpy()  # heel and big toe of each foot
    contact = [k[f"{side}_{point}"] for side in ("left", "right") for point in ("heel", "big_toe")]
    np.testing.assert_array_equal(feet, np.stack(contact))


# --- model files -----------------------------------------------------------------


def _fake_chumpy():
    """A stand-in 'chumpy' module, as the official SMPL pickles reference it."""
    ch = types.ModuleType("chumpy.ch")

    class Ch:
        def __init__(self, x):
            self.x = x

        def __getstate__(self):
            return {"x": self.x, "label": "", "_depends_on_deps": {}}

    Ch.__module__, Ch.__qualname__ = "chumpy.ch", "Ch"
    ch.Ch = Ch
    return ch


def test_loads_pickle_with_chumpy_objects_without_chumpy(tmp_path):
    import scipy.sparse

    arrays = build_standin()
    chumpy = types.ModuleType("chumpy")
    chumpy.ch = _fake_chumpy()
    sys.modules["chumpy"], sys.modules["chumpy.ch"] = chumpy, chumpy.ch
    try:
        data = {
            "v_template": chumpy.ch.Ch(arrays["v_template"]),
            "shapedirs": chumpy.ch.Ch(arrays["shapedirs"]),
            "posedirs": chumpy.ch.Ch(arrays["posedirs"]),
            "weights": chumpy.ch.Ch(arrays["weights"]),
            "J_regressor": scipy.sparse.csc_matrix(arrays["J_regressor"]),
            "f": arrays["f"],
            "kintree_table": arrays["kintree_table"],
            "bs_style": "lbs",
            "coco_face_vertices": arrays["coco_face_vertices"],
            "foot_keypoint_vertices": arrays["foot_keypoint_vertices"],
        }
        path = tmp_path / "SMPL_NEUTRAL.pkl"
        path.write_bytes(pickle.dumps(data, protocol=2))
    finally:
        del sys.modules["chumpy"], sys.modules["chumpy.ch"]
    loaded = load_body_model(path)
    np.testing.assert_array_equal(loaded.v_template, arrays["v_template"])
    np.testing.assert_array_equal(loaded.J_regressor, arrays["J_regressor"])
    assert loaded.posedirs.shape[2] == 207


class _Exploit:
    def __reduce__(self):
        import os

        return (os.system, ("echo pwned > /tmp/capture4d-pwned",))


def test_refuses_pickle_that_would_run_code(tmp_path):
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps({"v_template": _Exploit()}))
    with pytest.raises(InputError, match=r"evil\.pkl: not a body-model file: refused to load posix\.system"):
        load_body_model(path)


def test_npz_model_and_shape_errors(tmp_path):
    arrays = build_standin()
    good = tmp_path / "model.npz"
    np.savez(good, **arrays)
    assert load_body_model(good).v_template.shape == arrays["v_template"].shape
    bad = dict(arrays, weights=arrays["weights"][:, :20])
    np.savez(tmp_path / "bad.npz", **bad)
    with pytest.raises(InputError, match=r"bad\.npz: array 'weights' has shape"):
        load_body_model(tmp_path / "bad.npz")
    with pytest.raises(InputError, match="body-model file not found"):
        load_body_model(tmp_path / "missing.pkl")
    (tmp_path / "notes.pkl").write_bytes(b"not a pickle")
    with pytest.raises(InputError, match="not a body-model file"):
        load_body_model(tmp_path / "notes.pkl")
