import numpy as np
import pytest

from capture4d.geometry import fit_yaw_translation, look_at, rigid, rot_z, rotation_angle_deg
from capture4d.views.drift import align_trajectory, drift_correction, offsets_at, ransac_yaw_translation
from capture4d.views.refine import HumanTerm, ViewFit, refine_trajectories
from capture4d.settings import RefineCameras, RegisterViews, defaults

REGISTER = defaults(RegisterViews)
MIN_CONF = defaults(RefineCameras).min_conf


def _path(n=120):
    t = np.linspace(0, 4, n)
    return np.array(
        [
            look_at(np.array([np.cos(a) * 2, np.sin(a) * 1.5, 1.4 + 0.05 * np.sin(3 * a)]), np.array([0.0, 0.0, 1.0]))
            for a in t
        ]
    )


def _scene_matches(c2w, points, K, rng, sigma_px):
    """The scene points in front of a camera and their pixels with noise, as a registration matches them."""
    w2c = np.linalg.inv(c2w)
    cam = points @ w2c[:3, :3].T + w2c[:3, 3]
    front = cam[:, 2] > 0.5
    pix = cam[front] @ K.T
    return {"points2D": pix[:, :2] / pix[:, 2:3] + rng.normal(0, sigma_px, (front.sum(), 2)), "points3D": points[front]}


def test_yaw_translation_scale_recovered_with_outliers():
    rng = np.random.default_rng(0)
    scene = _path()
    scale, yaw_true, trans = 0.9, 1.1, np.array([3.0, -2.0, 0.4])
    # The phone's world: scene = scale Rz(yaw) phone + trans.
    phone_pos = (scene[:, :3, 3] - trans) @ rot_z(yaw_true) / scale
    phone_rot = rot_z(-yaw_true) @ scene[:, :3, :3]
    target = scene[:, :3, 3].copy()
    outliers = rng.choice(len(target), 20, replace=False)
    target[outliers] += rng.normal(0, 1.0, (20, 3))
    s, yaw, t, inliers = ransac_yaw_translation(phone_pos, target, phone_rot, scene[:, :3, :3], 0.05, True, rng)
    assert s == pytest.approx(scale, rel=1e-9)
    assert yaw == pytest.approx(yaw_true, abs=1e-9)
    np.testing.assert_allclose(t, trans, atol=1e-9)
    assert inliers.sum() == 100 and not inliers[outliers].any()


def test_closed_form_fit_without_scale_is_exact():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(30, 3))
    dst = src @ rot_z(-2.5).T + np.array([1.0, 2.0, 3.0])
    s, yaw, t = fit_yaw_translation(src, dst)
    assert s == 1.0 and yaw == pytest.approx(-2.5)
    np.testing.assert_allclose(t, [1, 2, 3], atol=1e-12)


def test_drift_correction_removes_smooth_drift_not_noise():
    times = np.linspace(0, 10, 301)
    drift = np.stack([0.02 * times, 0.01 * np.sin(times / 3), np.zeros_like(times)], 1)
    sampled = np.arange(0, 301, 8)
    noise = np.random.default_rng(2).normal(0, 0.002, (len(sampled), 3))
    knots, knot_offsets = drift_correction(times[sampled], drift[sampled] + noise, times, 2.0, 1.0)
    assert np.abs(offsets_at(knots, knot_offsets, times) - drift).max() < 0.006


def test_align_trajectory_corrects_drift_to_millimetres():
    rng = np.random.default_rng(3)
    scene = _path(300)
    phone_from_scene = rigid(rot_z(0.7), np.array([-4.0, 1.0, 0.2]))
    phone = phone_from_scene @ scene
    travelled = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(scene[:, :3, 3], axis=0), axis=1))])
    phone[:, :3, 3] += 0.01 * travelled[:, None] * np.array([0.6, 0.8, 0.0])  # 1% drift
    registered = {int(f): scene[f] for f in range(0, 300, 8)}
    c2w, report, _ = align_trajectory(
        phone, registered, 30.0, 0.15, False, 2.0, 1.0, rng, REGISTER.outlier_m, REGISTER.outlier_deg
    )
    error = np.linalg.norm(c2w[:, :3, 3] - scene[:, :3, 3], axis=1)
    assert report["centre_residual_before_m"]["median"] > 0.01
    assert np.median(error) < 0.003 and report["centre_residual_after_m"]["max"] < 0.005


def test_reprojection_refinement_fixes_a_yaw_error():
    """Registered frames with their 2D-3D matches; start 0.5 degrees off in yaw."""
    rng = np.random.default_rng(4)
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    scene = _path(90)
    points = rng.uniform([-3, -3, 0], [3, 3, 2.5], (400, 3))
    details = {}
    for f in range(0, 90, 6):
        w2c = np.linalg.inv(scene[f])
        cam = points @ w2c[:3, :3].T + w2c[:3, 3]
        front = cam[:, 2] > 0.5
        pix = cam[front] @ K.T
        details[f] = {
            "points2D": pix[:, :2] / pix[:, 2:3] + rng.normal(0, 0.3, (front.sum(), 2)),
            "points3D": points[front],
        }
    times = np.arange(90) / 30.0
    knots = np.linspace(0, times[-1], 3)
    parameters = {
        "scale": 1.0,
        "yaw": np.radians(0.5),
        "translation": np.zeros(3),
        "knots": knots,
        "knot_offsets": np.zeros((3, 3)),
        "knot_rotations": np.zeros((3, 3)),
        "inlier_frames": np.array(sorted(details)),
    }
    (refined,), report = refine_trajectories([ViewFit(scene, details, K, parameters)], 30.0, 1.0, None)
    assert report["scene_reprojection_px_after"] < 0.5 < report["scene_reprojection_px_before"]
    assert abs(report["yaw_deg"][0]) < 0.02
    np.testing.assert_allclose(refined[:, :3, 3], scene[:, :3, 3], atol=0.005)
    assert rotation_angle_deg(refined[:, :3, :3], scene[:, :3, :3]).max() < 0.02


def test_two_view_human_consistency_pulls_a_view_without_scene_matches():
    """View 2 has no scene matches; the performer seen by both views fixes its yaw and offset."""
    rng = np.random.default_rng(6)
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    frames = 90
    t = np.arange(frames) / 30.0
    body = rng.uniform(-0.3, 0.3, (1, 17, 3)) + np.stack([0.3 * t, 0.2 * np.sin(t), 1.0 + 0 * t], 1)[:, None]
    cams = [
        np.array([look_at(np.array([0.1 * s, -3.0, 1.4]), np.array([0.1 * s, 0.0, 1.0])) for s in t]),
        np.array([look_at(np.array([3.0, 0.1 * s, 1.4]), np.array([0.0, 0.1 * s, 1.0])) for s in t]),
    ]
    from capture4d.geometry import project_points, projection_matrices

    keypoints = np.stack(
        [
            np.concatenate([project_points(body, projection_matrices(K, c)), np.full((frames, 17, 1), 0.9)], -1)
            for c in cams
        ]
    )
    points = rng.uniform([-3, -3, 0], [3, 3, 2.5], (300, 3))
    details = {}
    for f in range(0, frames, 6):
        w2c = np.linalg.inv(cams[0][f])
        cam = points @ w2c[:3, :3].T + w2c[:3, 3]
        front = cam[:, 2] > 0.5
        pix = cam[front] @ K.T
        details[f] = {"points2D": pix[:, :2] / pix[:, 2:3], "points3D": points[front]}

    def parameters(yaw, translation, registered, duration_s):
        return {
            "scale": 1.0,
            "yaw": yaw,
            "translation": np.asarray(translation, float),
            "knots": np.linspace(0, duration_s, 3),
            "knot_offsets": np.zeros((3, 3)),
            "knot_rotations": np.zeros((3, 3)),
            "inlier_frames": np.array(registered),
        }

    # View 2's recording starts 10 frames earlier (held still): its trajectory rows are
    # the keypoints' frames plus 10.
    lead = np.concatenate([np.repeat(cams[1][:1], 10, 0), cams[1]])
    fits = [
        ViewFit(cams[0], details, K, parameters(0.0, [0, 0, 0], sorted(details), t[-1])),
        ViewFit(lead, {}, K, parameters(np.radians(1.0), [0.05, -0.03, 0.0], [], (frames + 9) / 30.0)),
    ]
    (c1, c2), report = refine_trajectories(
        fits, 30.0, 1.0, HumanTerm(keypoints, 1.0, MIN_CONF, rows=[np.arange(frames), np.arange(frames) + 10])
    )
    assert len(c2) == frames + 10
    c2 = c2[10:]
    assert report["human_two_view_px_after"] < 0.1 < report["human_two_view_px_before"]
    # The camera's heading is fixed (the rotation knots take it); the yaw of its short path is not observable.
    assert rotation_angle_deg(c2[:, :3, :3], cams[1][:, :3, :3]).max() < 0.1
    # Two views fix their relative pose but not the baseline's length: only the offset
    # across the baseline is observable from the performer alone.
    baseline = cams[1][:, :3, 3] - cams[0][:, :3, 3]
    baseline /= np.linalg.norm(baseline, axis=1, keepdims=True)
    error = c2[:, :3, 3] - cams[1][:, :3, 3]
    across = error - np.einsum("ij,ij->i", error, baseline)[:, None] * baseline
    assert np.linalg.norm(across, axis=1).max() < 0.01 < np.linalg.norm(error, axis=1).max()


def test_person_region_prefers_the_mask_and_pads_it():
    from capture4d.views.absolute_pose import person_region

    mask = np.zeros((100, 80), bool)
    mask[40:60, 30:40] = True
    region = person_region((100, 80), np.array([0, 0, 79, 99]), mask, pad_px=5)
    assert region[35, 35] and region[50, 44] and not region[20, 35] and not region[50, 50]
    boxed = person_region((100, 80), np.array([10, 20, 30, 40]), None, pad_px=5)
    assert boxed[15, 5] and boxed[45, 35] and not boxed[50, 50]
    assert not person_region((100, 80), None, None).any()


def _drifting_phone(scene: np.ndarray, heading_deg: np.ndarray, tilt_deg: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """The phone's record of ``scene`` with a known smooth drift: each camera turned about its
    own centre (heading about z, tilt about x), its centre moved, then seen in the phone world."""
    from scipy.spatial.transform import Rotation

    turn = Rotation.from_rotvec(np.radians(np.stack([tilt_deg, 0 * tilt_deg, heading_deg], 1))).as_matrix()
    drifted = scene.copy()
    drifted[:, :3, :3] = turn @ scene[:, :3, :3]
    drifted[:, :3, 3] += offset
    return rigid(rot_z(0.7), np.array([-4.0, 1.0, 0.2])) @ drifted


def _noisy(
    c2w: np.ndarray, rng: np.random.Generator, centre_m: float = 0.002, rotation_deg: float = 0.03
) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    out = c2w.copy()
    out[:3, :3] = Rotation.from_rotvec(np.radians(rng.normal(0, rotation_deg, 3))).as_matrix() @ c2w[:3, :3]
    out[:3, 3] += rng.normal(0, centre_m, 3)
    return out


def _smooth_drift(n: int):
    t = np.arange(n) / 30.0
    heading = 1.2 * np.sin(t / 2.5) + 0.3 * t  # degrees: up to ~2.5
    tilt = 0.15 * np.sin(t / 3.0)
    offset = np.stack([0.01 * t, -0.008 * t + 0.01 * np.sin(t), 0.002 * t], 1)
    return heading, tilt, offset


def test_drift_model_recovers_a_smooth_rotation_and_translation_drift():
    rng = np.random.default_rng(7)
    n = 300
    scene = _path(n)
    heading, tilt, offset = _smooth_drift(n)
    phone = _drifting_phone(scene, heading, tilt, offset)
    registered = {int(f): _noisy(scene[f], rng) for f in range(0, n, 6)}
    c2w, report, parameters = align_trajectory(
        phone, registered, 30.0, 0.15, False, 1.0, 1.0, rng, REGISTER.outlier_m, REGISTER.outlier_deg
    )
    centre = np.linalg.norm(c2w[:, :3, 3] - scene[:, :3, 3], axis=1)
    rotation = rotation_angle_deg(c2w[:, :3, :3], scene[:, :3, :3])
    assert report["rotation_residual_before_deg"]["median"] > 0.5
    assert np.median(centre) < 0.002 and centre.max() < 0.01  # the largest at the ends
    assert np.median(rotation) < 0.03 and rotation.max() < 0.08
    assert report["inliers"] == len(registered) and report["outlier_frames"] == []
    low, high = report["heading_correction_deg"]
    assert high - low == pytest.approx(np.ptp(heading), abs=0.1)


def test_a_wrong_registration_does_not_bend_the_drift():
    """One registration 6 cm and 3 degrees off (inside the rigid fit's 15 cm RANSAC gate), one far off."""
    n = 300
    scene = _path(n)
    heading, tilt, offset = _smooth_drift(n)
    phone = _drifting_phone(scene, heading, tilt, offset)
    rng = np.random.default_rng(8)
    registered = {int(f): _noisy(scene[f], rng) for f in range(0, n, 6)}
    clean, _, _ = align_trajectory(
        phone,
        registered,
        30.0,
        0.15,
        False,
        1.0,
        1.0,
        np.random.default_rng(0),
        REGISTER.outlier_m,
        REGISTER.outlier_deg,
    )
    wrong = dict(registered)
    wrong[150] = rigid(rot_z(np.radians(3.0)), np.array([0.0, 0.0, 0.0])) @ scene[150]
    wrong[150][:3, 3] = scene[150, :3, 3] + np.array([0.05, -0.03, 0.01])
    wrong[60] = scene[60] @ rigid(np.eye(3), np.array([0.4, 0.3, -0.5]))
    c2w, report, parameters = align_trajectory(
        phone, wrong, 30.0, 0.15, False, 1.0, 1.0, np.random.default_rng(0), REGISTER.outlier_m, REGISTER.outlier_deg
    )
    assert report["outlier_frames"] == [60, 150] and 150 not in parameters["inlier_frames"]
    assert np.linalg.norm(c2w[:, :3, 3] - clean[:, :3, 3], axis=1).max() < 0.002
    assert rotation_angle_deg(c2w[:, :3, :3], clean[:, :3, :3]).max() < 0.03


def test_refinement_keeps_the_centres_when_only_the_rotation_drifts():
    """Heading drifts 2 degrees, centres do not: the refinement turns the cameras, it does
    not move them to absorb the rotation."""
    rng = np.random.default_rng(9)
    K = np.array([[460.0, 0, 320], [0, 460.0, 180], [0, 0, 1]])
    n = 240
    scene = _path(n)
    heading = np.linspace(0, 2.0, n) + 0.4 * np.sin(np.arange(n) / 30.0)
    phone = _drifting_phone(scene, heading, 0 * heading, np.zeros((n, 3)))
    points = rng.uniform([-3, -3, 0], [3, 3, 2.5], (500, 3))
    details, registered = {}, {}
    for f in range(0, n, 8):
        details[f] = _scene_matches(scene[f], points, K, rng, 0.5)
        registered[f] = _noisy(scene[f], rng, 0.003, 0.05)
    start, _, parameters = align_trajectory(
        phone, registered, 30.0, 0.15, False, 1.0, 1.0, rng, REGISTER.outlier_m, REGISTER.outlier_deg
    )
    (refined,), report = refine_trajectories([ViewFit(phone, details, K, parameters)], 30.0, 1.0, None)
    centre = np.linalg.norm(refined[:, :3, 3] - scene[:, :3, 3], axis=1)
    rotation = rotation_angle_deg(refined[:, :3, :3], scene[:, :3, :3])
    assert report["scene_reprojection_px_after"] < report["scene_reprojection_px_before"]
    assert np.median(centre) < 0.002 and centre.max() < 0.005
    assert np.median(rotation) < 0.02 and rotation.max() < 0.08  # the largest after the last registered frame
    assert np.median(centre) <= np.median(np.linalg.norm(start[:, :3, 3] - scene[:, :3, 3], axis=1)) + 0.0005


def test_refinement_fixes_both_views_from_their_scene_points():
    """Two views, each with scene matches and its own start error (yaw, centre offset,
    heading knots): the joint refinement brings both back."""
    rng = np.random.default_rng(10)
    K = np.array([[460.0, 0, 180], [0, 460.0, 320], [0, 0, 1]])
    n = 150
    t = np.arange(n) / 30.0
    points = rng.uniform([-3, -3, 0], [3, 3, 2.5], (400, 3))
    cams = [_path(n), np.array([look_at(np.array([3.0, 0.3 * s - 0.5, 1.4]), np.array([0.0, 0.0, 1.0])) for s in t])]
    fits = []
    for v, scene in enumerate(cams):
        details = {}
        for f in range(0, n, 6):
            details[f] = _scene_matches(scene[f], points, K, rng, 0.3)
        knots = np.linspace(0, t[-1], 6)
        rotations = np.zeros((6, 3))
        rotations[:, 2] = np.radians([0.0, 0.2, -0.3, 0.1, 0.4, 0.0]) * (v + 1)
        parameters = {
            "scale": 1.0,
            "yaw": np.radians(0.3 * (v + 1)),
            "translation": np.array([0.02, -0.01 * v, 0.0]),
            "knots": knots,
            "knot_offsets": np.zeros((6, 3)),
            "knot_rotations": rotations,
            "inlier_frames": np.array(sorted(details)),
        }
        # The phone's poses are the truth with the start's yaw undone, so the truth is at yaw 0.
        phone = cams[v].copy()
        phone[:, :3, :3] = rot_z(-parameters["yaw"]) @ phone[:, :3, :3]
        fits.append(ViewFit(phone, details, K, parameters))
    refined, report = refine_trajectories(fits, 30.0, 0.3, None)
    assert report["scene_reprojection_px_after"] < 0.5 < report["scene_reprojection_px_before"]
    for c2w, truth in zip(refined, cams):
        assert np.linalg.norm(c2w[:, :3, 3] - truth[:, :3, 3], axis=1).max() < 0.004
        assert rotation_angle_deg(c2w[:, :3, :3], truth[:, :3, :3]).max() < 0.03
