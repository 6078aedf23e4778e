import numpy as np
import pytest

from capture4d.body.skeleton import KEYPOINT_FLIP, KEYPOINTS
from capture4d.geometry import look_at
from capture4d.human.fit import keypoint_weights
from capture4d.human.triangulate import dlt, project_points, projection_matrices, refine, triangulate

K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])


def _setup(frames=30, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / 30
    base = rng.uniform(-0.3, 0.3, (len(KEYPOINTS), 3)) + np.array([0.0, 0.0, 1.0])
    points = base[None] + np.stack([0.5 * t, 0.2 * np.sin(2 * t), 0 * t], 1)[:, None]
    cams = [np.array([look_at(np.array([0.2 * s, -3.0, 1.4]), np.array([0.2 * s, 0.0, 1.0])) for s in t]),
            np.array([look_at(np.array([3.0, 0.2 * s, 1.4]), np.array([0.0, 0.2 * s, 1.0])) for s in t])]
    P = np.stack([projection_matrices(K, c) for c in cams])
    pix = np.stack([project_points(P[v], points) for v in range(2)])
    keypoints = np.concatenate([pix, np.full(pix.shape[:-1] + (1,), 0.9)], -1)
    return points, P, keypoints


def test_dlt_recovers_points_exactly():
    points, P, keypoints = _setup()
    got = dlt(P, keypoints[..., :2], keypoints[..., 2])
    np.testing.assert_allclose(got, points, atol=1e-6)


def test_thresholds_and_gate():
    points, P, keypoints = _setup()
    keypoints[0, 3, 5, 2] = 0.5  # below the release's per-view threshold
    keypoints[1, 4, 6, :2] += 60  # a wrong detection
    result = triangulate(keypoints, P)
    assert not result["valid"][3, 5] and not result["valid"][4, 6]
    assert result["valid"].sum() == 30 * len(KEYPOINTS) - 2


def test_left_right_swap_in_one_view_is_repaired():
    points, P, keypoints = _setup()
    keypoints[1, 10] = keypoints[1, 10][list(KEYPOINT_FLIP)]
    result = triangulate(keypoints, P)
    assert result["swapped"][1, 10] and result["swapped"].sum() == 1
    np.testing.assert_allclose(result["joints"][10], points[10], atol=1e-6)


def test_refinement_smooths_noise_and_fills_gaps():
    points, P, keypoints = _setup(60)
    rng = np.random.default_rng(5)
    noisy = keypoints.copy()
    noisy[..., :2] += rng.normal(0, 3.0, noisy[..., :2].shape)
    noisy[:, 20:25, 9, 2] = 0.0  # a joint missing for five frames in both views
    result = triangulate(noisy, P)
    assert not result["valid"][20:25, 9].any()
    raw_error = np.linalg.norm(result["joints"][result["valid"]] - points[result["valid"]], axis=-1).mean()
    refined = refine(result["start"], result["keypoints"], P, smooth_weight=10000.0, iterations=100)
    error = np.linalg.norm(refined - points, axis=-1)
    assert error.mean() < 0.8 * raw_error
    assert error[20:25, 9].max() < 0.05


def test_a_detector_without_feet_leaves_them_out():
    points, P, keypoints = _setup(40)
    rng = np.random.default_rng(6)
    keypoints[..., :2] += rng.normal(0, 2.0, keypoints[..., :2].shape)
    without_feet = keypoints.copy()
    without_feet[:, :, 17:, 2] = 0.0  # COCO-17 only: the feet are never detected
    full = refine(triangulate(keypoints, P)["start"], keypoints, P, iterations=100)
    result = triangulate(without_feet, P)
    assert not result["valid"][:, 17:].any()
    refined = refine(result["start"], result["keypoints"], P, iterations=100)
    assert np.isfinite(refined).all()
    body_error = np.linalg.norm(refined[:, :17] - points[:, :17], axis=-1).mean()
    assert body_error < 1.2 * np.linalg.norm(full[:, :17] - points[:, :17], axis=-1).mean()
    weights = keypoint_weights(result["valid"])
    assert not weights[:, 17:].any() and weights[:, :17].min() >= 0.5
