import subprocess
import sys

import numpy as np

from capture4d.body.skeleton import KEYPOINT_FLIP, KEYPOINT_INDEX, KEYPOINTS
from capture4d.geometry import dlt, look_at, project_points, projection_matrices
from capture4d.human.fit import keypoint_weights
from capture4d.human.triangulate import STATUS, repair_swaps, triangulate_keypoints
from capture4d.settings import Triangulate, defaults

K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
SETTINGS = defaults(Triangulate)
FPS = 30.0


def _setup(frames=30, seed=0, conf=0.9):
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / FPS
    base = rng.uniform(-0.3, 0.3, (len(KEYPOINTS), 3)) + np.array([0.0, 0.0, 1.0])
    points = base[None] + np.stack([0.5 * t, 0.2 * np.sin(2 * t), 0 * t], 1)[:, None]
    cams = [
        np.array([look_at(np.array([0.2 * s, -3.0, 1.4]), np.array([0.2 * s, 0.0, 1.0])) for s in t]),
        np.array([look_at(np.array([3.0, 0.2 * s, 1.4]), np.array([0.0, 0.2 * s, 1.0])) for s in t]),
    ]
    P = np.stack([projection_matrices(K, c) for c in cams])
    pix = np.stack([project_points(points, P[v]) for v in range(2)])
    keypoints = np.concatenate([pix, np.full(pix.shape[:-1] + (1,), conf)], -1)
    return points, P, keypoints


def _error(joints, points):
    return np.linalg.norm(joints - points, axis=-1)


def test_dlt_recovers_points_exactly_and_needs_two_views():
    points, P, keypoints = _setup()
    weights = keypoints[..., 2].copy()
    weights[1, 3, 4] = 0.0
    got = dlt(P, keypoints[..., :2], weights)
    assert np.isnan(got[3, 4]).all()
    got[3, 4] = points[3, 4]
    np.testing.assert_allclose(got, points, atol=1e-6)


def test_low_confidence_joints_are_kept_and_weighted():
    # A real detector's confidences cluster at 0.55-0.70: the release's 0.6 per view and 0.36
    # product would drop most of these; every one is a good detection.
    points, P, keypoints = _setup()
    keypoints[..., 2] = np.random.default_rng(1).uniform(0.3, 0.7, keypoints.shape[:-1])
    result = triangulate_keypoints(keypoints, P, FPS, SETTINGS)
    assert result["valid"].all()
    assert result["status_counts"][STATUS.index("two_views")] == result["valid"].size
    assert _error(result["joints"], points).max() < 1e-3


def test_a_wrong_detection_is_outweighed_and_counted():
    points, P, keypoints = _setup(seed=2)
    rng = np.random.default_rng(3)
    keypoints[..., :2] += rng.normal(0, 1.0, keypoints[..., :2].shape)
    keypoints[1, 12, 9, :2] += 80  # one view's wrist lands on something else
    result = triangulate_keypoints(keypoints, P, FPS, SETTINGS)
    plain = dlt(P, keypoints[..., :2], keypoints[..., 2])
    assert _error(plain[12, 9], points[12, 9]) > 0.1
    assert _error(result["joints"][12, 9], points[12, 9]) < 0.02
    assert result["status"][12, 9] == STATUS.index("one_view_in_time")  # kept: the other view and time agree
    assert result["residual_px"][1, 12, 9] > 60


def test_left_right_swap_in_one_view_is_repaired():
    points, P, keypoints = _setup()
    keypoints[1, 10] = keypoints[1, 10][list(KEYPOINT_FLIP)]
    result = triangulate_keypoints(keypoints, P, FPS, SETTINGS)
    assert result["swapped"][1, 10] and result["swapped"].sum() == 1
    np.testing.assert_allclose(result["joints"][10], points[10], atol=1e-3)


def test_a_flip_without_comparable_joints_never_wins():
    # Both views see only the left side in frame 10. With the right side exchanged in, the
    # flipped trial has no joint both views see: the release's repair scored that trial 0 and
    # flipped this correct frame; a trial with nothing to compare must not win.
    points, P, keypoints = _setup()
    keypoints[..., :2] += np.random.default_rng(4).normal(0, 0.5, keypoints[..., :2].shape)
    left = np.array(["left" in name for name in KEYPOINTS])
    keypoints[:, 10, ~left, 2] = 0.0
    repaired, swapped = repair_swaps(keypoints, P, floor_conf=0.1)
    assert not swapped.any()
    np.testing.assert_array_equal(repaired, keypoints)


def test_refinement_beats_dlt_on_heavy_tailed_noise():
    points, P, keypoints = _setup(120, seed=5)
    rng = np.random.default_rng(6)
    keypoints[..., :2] += 2.0 * rng.standard_t(2, keypoints[..., :2].shape)  # heavy tails, like a real detector
    keypoints[..., 2] = rng.uniform(0.3, 0.9, keypoints.shape[:-1])
    result = triangulate_keypoints(keypoints, P, FPS, SETTINGS)
    plain = _error(dlt(P, keypoints[..., :2], keypoints[..., 2]), points)
    refined = _error(result["joints"], points)
    assert result["converged"] and result["iterations"] < SETTINGS.iterations
    assert np.median(refined) < 0.7 * np.median(plain)
    assert np.percentile(refined, 90) < 0.6 * np.percentile(plain, 90)
    assert result["valid"].mean() > 0.97


def test_short_gaps_are_filled_long_ones_dropped_with_reasons():
    points, P, keypoints = _setup(90, seed=7)
    keypoints[..., :2] += np.random.default_rng(8).normal(0, 1.0, keypoints[..., :2].shape)
    knee, ankle = KEYPOINT_INDEX["left_knee"], KEYPOINT_INDEX["left_ankle"]
    keypoints[:, 20:24, knee, 2] = 0.0  # both views, 4 frames (0.13 s)
    keypoints[1, 30:80, ankle, 2] = 0.0  # one view, 50 frames (1.7 s)
    keypoints[1, 30:80:10, ankle, 2] = 0.005  # a few of them below floor_conf
    result = triangulate_keypoints(keypoints, P, FPS, SETTINGS)
    status = result["status"]
    assert (status[20:24, knee] == STATUS.index("filled_in_time")).all()
    assert _error(result["joints"][20:24, knee], points[20:24, knee]).max() < 0.03
    gap = SETTINGS.max_gap_s * FPS
    near = np.r_[30 : 30 + int(gap), 80 - int(gap) : 80]  # within max_gap_s of frames 29 and 80
    assert (status[near, ankle] == STATUS.index("one_view_in_time")).all()
    assert (status[45:65, ankle] == STATUS.index("one_view_only")).all()
    assert not result["valid"][45:65, ankle].any()
    counts = dict(zip(result["status_names"], result["status_counts"]))
    assert counts["one_view_only"] == (status == STATUS.index("one_view_only")).sum() > 0
    assert sum(counts.values()) == status.size


def test_a_detector_without_feet_leaves_them_out():
    points, P, keypoints = _setup(40)
    keypoints[..., :2] += np.random.default_rng(6).normal(0, 2.0, keypoints[..., :2].shape)
    full = triangulate_keypoints(keypoints, P, FPS, SETTINGS)["joints"]
    without_feet = keypoints.copy()
    without_feet[:, :, 17:, 2] = 0.0  # COCO-17 only: the feet are never detected
    result = triangulate_keypoints(without_feet, P, FPS, SETTINGS)
    assert not result["valid"][:, 17:].any() and np.isfinite(result["joints"]).all()
    assert (result["status"][:, 17:] == STATUS.index("not_detected")).all()
    body_error = _error(result["joints"][:, :17], points[:, :17]).mean()
    assert body_error < 1.2 * _error(full[:, :17], points[:, :17]).mean()
    weights = keypoint_weights(result["valid"])
    assert not weights[:, 17:].any() and weights[:, :17].min() >= 0.5


def test_triangulation_does_not_load_torch():
    code = "import sys, capture4d.human.triangulate; sys.exit('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
