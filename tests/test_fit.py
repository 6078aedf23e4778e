import numpy as np
import pytest
import torch

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.demo.capture import demo_motion
from capture4d.demo.room import build_room
from capture4d.body.skeleton import KEYPOINTS
from capture4d.body.soles import foot_vertex_sets
from capture4d.human import evaluate as metrics
from capture4d.human.fit import FitWeights, GMMPrior, contact_frames, fit, ground_for_feet, height_lookup, initial_guess


@pytest.fixture(scope="module")
def truth():
    """Two seconds of the demo's walk, with a known non-zero shape."""
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    betas = torch.tensor([0.5, -0.3, 0.4, 0, 0.2, 0, 0, 0, 0, 0], dtype=torch.float64)
    _, motion = demo_motion(model, betas, build_room(0), 30.0)
    frames = slice(15, 75)
    params = {k: torch.as_tensor(motion[k][frames]) for k in ("global_orient", "body_pose", "transl")}
    with torch.no_grad():
        out = model(params["global_orient"], params["body_pose"], betas, params["transl"])
        coco = model.keypoints(out["vertices"], out["joints"]).numpy()
    return model, coco, out["joints"].numpy(), model.feet(out["vertices"]).numpy(), betas.numpy()


def _flat_floor():
    return {"height": np.zeros((60, 60), np.float32), "x": np.arange(60) * 0.1 - 1, "y": np.arange(60) * 0.1 - 1,
            "cell_m": 0.1, "floor_z": 0.0}


def test_initial_guess_faces_the_right_way(truth):
    model, coco, joints, _, _ = truth
    guess = initial_guess(model, torch.as_tensor(coco))
    with torch.no_grad():
        out = model(guess["global_orient"], guess["body_pose"], guess["betas"], guess["transl"])
    pelvis_error = np.linalg.norm(out["joints"][:, 0].numpy() - joints[:, 0], axis=1)
    assert np.median(pelvis_error) < 0.05
    hips = out["joints"][:, 1] - out["joints"][:, 2]  # left minus right hip
    truth_hips = joints[:, 1] - joints[:, 2]
    assert np.all(np.einsum("ij,ij->i", hips.numpy(), truth_hips) > 0)


def _fit_clean(truth, **weights):
    model, coco, _, _, _ = truth
    return fit(model, coco, np.ones(coco.shape[:2]), np.zeros((0, len(coco), len(KEYPOINTS), 3)),
               np.zeros((0, len(coco), 3, 4)), _flat_floor(), 30.0, FitWeights(reprojection=0.0, **weights))


def test_fit_recovers_known_motion_from_clean_keypoints(truth):
    _, coco, joints, _, betas = truth
    result = _fit_clean(truth, feet_still=0.0)
    assert metrics.mpjpe(result["keypoints"], coco) < 2.0  # mm
    assert metrics.mpjpe(result["joints"], joints) < 10.0
    assert result["history"]["stage_b"][-1] < result["history"]["stage_b_wide"][0]
    assert np.abs(result["betas"][:3] - betas[:3]).max() < 0.5


def test_scene_terms_cost_little_on_clean_keypoints(truth):
    _, coco, joints, feet, _ = truth
    result = _fit_clean(truth)
    assert metrics.mpjpe(result["keypoints"], coco) < 15.0  # the contact term holds heels down a little long
    assert result["feet"][..., 2].min() > -0.025  # a soft constraint: at most a little into the floor


def test_no_foot_vertex_sinks_into_a_raised_floor(truth):
    # The keypoints put the soles on z = 0; the scene says the floor is 2 cm higher. The
    # scene term covers every vertex of both feet (toes and heel edges included), not just
    # their heel and toe points, and keeps them within a few millimetres of the surface.
    model, coco, _, _, _ = truth
    floor = _flat_floor()
    floor["height"] += 0.02
    result = fit(model, coco, np.ones(coco.shape[:2]), np.zeros((0, len(coco), len(KEYPOINTS), 3)),
                 np.zeros((0, len(coco), 3, 4)), floor, 30.0, FitWeights(reprojection=0.0, feet_still=0.0))
    feet = model.pose(result)["vertices"][:, np.concatenate(foot_vertex_sets(model.weights.numpy()))]
    assert feet[..., 2].min() > 0.02 - 0.005
    assert metrics.mpjpe(result["keypoints"], coco) < 25.0  # mm: the body rose with its feet


def test_height_lookup_and_contacts():
    grid = _flat_floor()
    grid["height"][30:, 30:] = 0.45  # a box
    xy = torch.tensor([[0.0, 0.0], [2.5, 2.5], [1.98, 2.5]])
    np.testing.assert_allclose(height_lookup(grid, xy).numpy()[:2], [0.0, 0.45])
    assert height_lookup(grid, xy).numpy()[2] > 0.3  # beside the box, interpolation raises the floor
    ground = ground_for_feet(grid)
    assert height_lookup(ground, xy).numpy()[2] == 0.0  # the feet's ground does not
    # ... and it is continuous across the cells, which the lowest of four corners is not.
    across = torch.stack([torch.linspace(1.9, 2.2, 301), torch.full((301,), 2.5)], -1)
    assert np.abs(np.diff(height_lookup(ground, across).numpy())).max() < 1.01 * 0.45 * 0.001 / 0.1  # the slope
    points = np.zeros((20, 2, 3))
    points[:, 1, 2] = np.r_[np.zeros(10), np.linspace(0, 0.3, 10)]  # the second foot point lifts
    contact = contact_frames(points, np.zeros((20, 2)), 30.0)
    assert contact[:, 0].all() and contact[:8, 1].all() and not contact[-5:, 1].any()


def test_gmm_prior_prefers_the_mean():
    rng = np.random.default_rng(0)
    means = rng.normal(0, 0.2, (3, 69))
    covars = np.stack([np.eye(69) * 0.05] * 3)
    prior = GMMPrior(means, covars, np.array([0.5, 0.3, 0.2]))
    at_mean = prior(torch.as_tensor(means[:1]).reshape(1, 23, 3))
    away = prior(torch.as_tensor(means[:1] + 0.5).reshape(1, 23, 3))
    assert at_mean < away


def test_foot_keypoints_set_the_feet_orientation(truth):
    # The ankles alone leave a foot free to turn about its ankle; the heel and toe keypoints fix it.
    model, keypoints, _, feet, _ = truth
    errors = {}
    ankles_only = np.ones(keypoints.shape[:2])
    ankles_only[:, 17:] = 0.0
    for name, weights in (("with feet", np.ones(keypoints.shape[:2])), ("ankles only", ankles_only)):
        result = fit(model, keypoints, weights, np.zeros((0, len(keypoints), len(KEYPOINTS), 3)),
                     np.zeros((0, len(keypoints), 3, 4)), _flat_floor(), 30.0, FitWeights(reprojection=0.0))
        errors[name] = np.linalg.norm(result["feet"] - feet, axis=-1).mean()
    assert errors["with feet"] < 0.005
    assert errors["with feet"] < 0.5 * errors["ankles only"]
