import numpy as np
import pytest

from capture4d.geometry import rot_z
from capture4d.human import evaluate as m


def _motion(frames=250, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None, None] / 30
    return rng.normal(0, 0.3, (1, 24, 3)) + np.concatenate([0.8 * t, 0.3 * np.sin(t), 0 * t], -1)


def test_similarity_transformed_motion_scores_zero():
    truth = _motion()
    pred = 1.1 * truth @ rot_z(0.4).T + np.array([2.0, -1.0, 0.3])
    assert m.wa_mpjpe(pred, truth) == pytest.approx(0, abs=1e-9)
    assert m.w_mpjpe(pred, truth) == pytest.approx(0, abs=1e-6)
    assert m.mpjpe(pred, truth) > 100
    assert m.rte_percent((pred / 1.1)[:, 0], truth[:, 0]) == pytest.approx(0, abs=1e-9)


def test_w_mpjpe_sees_drift_that_wa_mpjpe_forgives():
    truth = _motion()
    pred = truth.copy()
    pred[..., 0] *= 1.0 + 0.2 * np.linspace(0, 1, len(pred))[:, None]  # growing stretch
    assert m.w_mpjpe(pred, truth) > m.wa_mpjpe(pred, truth) > 0


def test_jitter_and_foot_sliding():
    truth = _motion()
    assert m.jitter_km_s3(truth, 30.0) == pytest.approx(0.0, abs=1e-2)
    shaky = truth + np.random.default_rng(1).normal(0, 0.01, truth.shape)
    assert m.jitter_km_s3(shaky, 30.0) > 1.0
    feet = np.zeros((10, 2, 3))
    feet[:, 1, 0] = np.arange(10) * 0.01  # the second point slides 1 cm per frame
    contact = np.ones((9, 2), bool)
    assert m.foot_sliding_mm(feet, contact) == pytest.approx(5.0)
    assert m.truth_contact(feet, 30.0)[:, 0].all() and not m.truth_contact(feet, 30.0)[:, 1].any()  # 0.3 m/s is moving


def test_stance_agreement_counts_true_contact_frames_held_and_held_frames_true():
    truth_pairs = np.zeros((9, 1), bool)
    truth_pairs[2:6] = True  # frames 2-6 truly in contact
    held = np.zeros((10, 1), bool)
    held[4:9] = True  # frames 4-8 held still: 3 of the 5 true ones, 3 of its 5 truly
    assert m.stance_agreement(held, truth_pairs) == {"recall": 0.6, "precision": 0.6}
    assert m.stance_agreement(np.zeros((10, 1), bool), np.zeros((9, 1), bool)) == {"recall": None, "precision": None}


def test_camera_errors():
    c2w = np.tile(np.eye(4), (5, 1, 1))
    other = c2w.copy()
    other[:, :3, 3] += [0.03, 0, 0]
    other[:, :3, :3] = rot_z(np.radians(2))
    errors = m.camera_errors(other, c2w)
    assert errors["centre_median_m"] == pytest.approx(0.03)
    assert errors["rotation_median_deg"] == pytest.approx(2.0)


def test_keypoints_are_measured_against_the_dlt_floor_on_the_keypoints_found():
    from capture4d.geometry import look_at, project_points, projection_matrices

    truth = _motion(120)[:, :23] + np.array([0.0, 3.0, 1.0])
    K = np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]])
    eyes = (np.array([-2.0, 0.0, 1.5]), np.array([3.0, 0.0, 1.5]))
    P = np.stack(
        [projection_matrices(K, np.stack([look_at(eye, truth[t].mean(0)) for t in range(len(truth))])) for eye in eyes]
    )
    rng = np.random.default_rng(1)
    pixels = project_points(truth[None], P) + rng.normal(0, 4.0, (2, *truth.shape[:2], 2))
    keypoints2d = np.concatenate([pixels, np.ones((*pixels.shape[:-1], 1))], -1)
    found = np.ones(23, bool)
    found[[18, 21]] = False  # never detected: left out, whatever the estimates hold there
    estimates = {"perfect": truth.copy(), "halfway": truth.copy()}
    estimates["perfect"][:, ~found] = 10.0
    floor_points = m.dlt(P, keypoints2d[..., :2], keypoints2d[..., 2])
    estimates["halfway"] = 0.5 * (truth + floor_points)
    report = m.keypoints_against_floor(estimates, keypoints2d, P, truth, found, fps=30.0)
    assert len(report["keypoints"]) == 21 and report["dlt_true_cameras"]["coverage"] == 1.0
    assert report["dlt_true_cameras"]["median_mm"] > 1.0
    assert report["perfect"]["median_mm"] == pytest.approx(0, abs=1e-9)
    assert report["halfway"]["median_to_floor"] == pytest.approx(0.5, abs=1e-6)


def test_an_offset_that_turns_with_the_body_is_its_constant_part():
    truth = _motion(120)[:, :23]
    yaw = np.linspace(0, 2 * np.pi, len(truth))
    # the true hips turn about z: left hip at -x, right at +x in the body's frame
    across = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], -1)
    truth[:, m.KEYPOINTS.index("left_hip")] = truth[:, 0] - 0.1 * across
    truth[:, m.KEYPOINTS.index("right_hip")] = truth[:, 0] + 0.1 * across
    frames = m._body_frames(truth)
    offset = np.zeros((23, 3))
    offset[m.KEYPOINTS.index("left_hip")] = [0.03, 0.0, 0.04]  # a detector's hip 5 cm up and in
    moved = truth + np.einsum("tki,jk->tji", frames, offset)  # the offset in each frame's body axes
    parts = m.error_parts_mm(moved, truth, frames, fps=30.0)
    assert parts["constant_mm"] == pytest.approx(50.0 / 23, rel=1e-6)
    assert parts["varying_mm"] == pytest.approx(0.0, abs=1e-9) and parts["fast_mm"] == pytest.approx(0.0, abs=1e-9)
    rng = np.random.default_rng(0)
    noisy = truth + rng.normal(0, 0.01, truth.shape)
    parts = m.error_parts_mm(noisy, truth, frames, fps=30.0)
    assert parts["constant_mm"] < 2.0 and 12.0 < parts["varying_mm"] < 20.0  # 10 mm per axis: about 16 mm per joint
    # White noise is fast: a running mean over 5 frames keeps a fifth of its variance, so about 0.9 of it is fast.
    assert 0.8 < parts["fast_mm"] / parts["varying_mm"] < 0.95


def test_an_error_that_drifts_over_seconds_is_slow_not_fast():
    truth = _motion(240)[:, :23]
    frames = m._body_frames(truth)
    t = np.arange(len(truth)) / 30.0
    # 2 cm with a period of 4 s: a landmark the detector places differently as the pose changes
    drift = 0.02 * np.sin(2 * np.pi * t / 4.0)
    moved = truth + drift[:, None, None] * np.array([1.0, 0.0, 0.0])
    moved[100:103, 5] = np.nan  # a joint missing for a few frames is left out, not counted as an error
    parts = m.error_parts_mm(moved, truth, frames, fps=30.0)
    assert parts["varying_mm"] > 10.0 and parts["fast_mm"] < 0.05 * parts["varying_mm"]
