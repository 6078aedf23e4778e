import cv2
import numpy as np
import pytest

from capture4d.demo.room import noise_texture
from capture4d.demo.sequence import _draw_cue
from capture4d.geometry import look_at, project
from capture4d.io import InputError, write_npz
from capture4d.views import read_synchronised
from capture4d.views.sync import common_interval, keypoint_offset, propose_start, speed_offset, spot_candidates
from capture4d.settings import SyncViews, defaults

SYNC = defaults(SyncViews)

K = np.array([[460.0, 0, 119.5], [0, 460.0, 159.5], [0, 0, 1]])
SIZE = (240, 320)  # width, height


def _jpeg(rgb: np.ndarray) -> np.ndarray:
    ok, data = cv2.imencode(".jpg", rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 92])
    return cv2.imdecode(data, cv2.IMREAD_COLOR)[..., ::-1]


def _laser_sequence(vanish: int, frames: int, hidden: range, seed: int = 0):
    """A floor-like texture 2.5 m away, filmed by a still camera: a laser dot wandering on it
    until ``vanish``, hidden behind a 'leg' in ``hidden`` frames; decoys in every frame (a
    white speck beside a red patch, a skin-coloured patch with a bright edge); JPEG-compressed."""
    rng = np.random.default_rng(seed)
    texture = (noise_texture(rng, SIZE[1], SIZE[0], ((0.55, 0.40, 0.25), (0.85, 0.70, 0.50))) * 230).astype(np.uint8)
    texture[150:180, 40:52] = (200, 40, 40)  # a red shoe ...
    texture[155:160, 52:57] = (235, 235, 235)  # ... beside a white print
    texture[200:212, 180:192] = (210, 150, 120)  # skin ...
    texture[204:206, 185:187] = (245, 220, 200)  # ... with a highlight
    c2w = np.eye(4)
    depth = np.full(SIZE[::-1], 2.5, np.float32)
    wander = np.cumsum(rng.normal(0, 0.001, (frames, 2)), 0)
    images, visible = [], []
    for f in range(frames):
        rgb = texture.copy()
        d = depth.copy()
        if f in hidden:
            d[80:130, 100:150] = 1.0  # something in front of the dot
        seen = 0
        if f < vanish:
            seen = _draw_cue(rgb, d, np.array([0.02 + wander[f, 0], -0.30 + wander[f, 1], 2.5]), K, c2w)
        images.append(_jpeg(np.clip(rgb + rng.normal(0, 2.0, rgb.shape), 0, 255).astype(np.uint8)))
        visible.append(seen)
    return images, np.array(visible)


def test_the_laser_dot_is_found_through_texture_decoys_occlusion_and_jpeg():
    images, visible = _laser_sequence(vanish=31, frames=70, hidden=range(12, 18))
    assert (visible[12:18] == 0).all() and (visible[:12] > 0).all()  # the test's dot is hidden there
    candidates = np.stack([spot_candidates(image) for image in images])
    proposal, signal = propose_start(candidates, np.array([image.mean() for image in images]), SYNC.window)
    assert proposal["cue"] == "spot" and proposal["start"] == 31
    assert proposal["hidden_frames"] == 6 and proposal["confidence"] > 0.2
    assert signal[:31].min() == 0 and signal[20:31].min() > 0  # unseen while hidden, seen up to the end


def test_the_dot_hidden_when_it_vanishes_gives_the_first_frame_it_was_not_seen():
    images, _ = _laser_sequence(vanish=30, frames=50, hidden=range(27, 40))
    candidates = np.stack([spot_candidates(image) for image in images])
    proposal, _ = propose_start(candidates, np.array([image.mean() for image in images]), SYNC.window)
    assert proposal["start"] == 27


def test_the_proposal_falls_back_to_a_flash():
    rng = np.random.default_rng(1)
    candidates = np.zeros((70, 5, 3))
    candidates[:, 0] = np.c_[rng.uniform(0, 300, 70), rng.uniform(0, 600, 70), np.full(70, 40.0)]  # no lasting spot
    brightness = np.r_[np.full(30, 200.0), np.full(40, 90.0)]
    proposal, _ = propose_start(candidates, brightness, SYNC.window)
    assert proposal == {"start": 30, "cue": "flash", "drop": 110.0, "confidence": 1.0}
    assert common_interval({"v1": 23, "v2": 10}, {"v1": 100, "v2": 80}) == 70


def _performer(times: np.ndarray, seed: int = 0) -> np.ndarray:
    """17 joints (T, 17, 3) of a body walking a curve and swinging its limbs in bursts, at any
    time (frames)."""
    rng = np.random.default_rng(seed)
    offsets = rng.normal(0, 0.25, (17, 3)) * [1, 1, 0] + np.c_[np.zeros((17, 2)), np.linspace(0.1, 1.7, 17)]
    phase = rng.uniform(0, 2 * np.pi, 17)
    bursts = rng.uniform(-2, 12, 12)  # seconds
    t = times[:, None] / 30.0
    energy = 0.2 + np.exp(-((t - bursts) ** 2) / (2 * 0.4**2)).sum(1, keepdims=True)
    centre = np.stack([1.0 * np.sin(0.4 * t[:, 0]), 0.8 * np.cos(0.3 * t[:, 0]), np.zeros(len(t))], 1)
    swing = (
        0.15
        * energy[..., None]
        * np.stack([np.sin(3 * t + phase), np.cos(2.5 * t + phase), 0.3 * np.sin(2 * t + phase)], -1)
    )
    return centre[:, None] + offsets + swing


def _view(points: np.ndarray, c2w: np.ndarray, rng, sigma_px=2.0, dropout=0.1) -> np.ndarray:
    uv = np.stack([project(p, K, c)[0] for p, c in zip(points, c2w)])
    uv += rng.normal(0, sigma_px, uv.shape)
    conf = np.where(rng.uniform(size=uv.shape[:2]) < dropout, 0.0, rng.uniform(0.5, 0.9, uv.shape[:2]))
    return np.concatenate([uv, conf[..., None]], -1)


def _moving_cameras(n: int, eye: np.ndarray, sway: float) -> np.ndarray:
    return np.array(
        [look_at(eye + sway * np.array([np.sin(f / 40), np.cos(f / 55), 0]), np.array([0.0, 0, 1.0])) for f in range(n)]
    )


@pytest.mark.parametrize("true_offset", [-23.0, 7.4, 31.6])
def test_the_keypoints_give_the_offset_below_a_frame(true_offset):
    """View 2's frame f + d shows view 1's frame f; the phones move (registered cameras per raw frame)."""
    rng = np.random.default_rng(int(true_offset * 10) % 7)
    n1, n2 = 260, 240
    cams1 = _moving_cameras(n1, np.array([0.0, -3.5, 1.4]), 0.3)
    cams2 = _moving_cameras(n2, np.array([3.2, 0.5, 1.4]), 0.3)
    kp1 = _view(_performer(np.arange(n1, dtype=float)), cams1, rng)
    kp2 = _view(_performer(np.arange(n2) - true_offset), cams2, rng)
    kp2[100:104, :, 2] = 0  # the detector lost the person
    kp2[50, :5, :2] += 80.0  # wrong detections
    result = keypoint_offset(kp1, kp2, K, cams1, K, cams2, SYNC.min_overlap, SYNC.truncate_px)
    assert result["offset"] == pytest.approx(true_offset, abs=0.35)
    assert result["confidence"] > 0.5


def _straight_walk(times: np.ndarray, seed: int, swing_m: float = 0.12) -> np.ndarray:
    """17 joints (T, 17, 3) walking a straight line at 0.4 m/s and swinging ``swing_m`` once a second."""
    rng = np.random.default_rng(seed)
    offsets = rng.normal(0, 0.2, (17, 3)) * [1, 1, 0] + np.c_[np.zeros((17, 2)), np.linspace(0.1, 1.7, 17)]
    phase = rng.uniform(0, 2 * np.pi, 17)
    t = times[:, None] / 30.0
    centre = np.stack([-1.5 + 0.4 * t[:, 0], np.zeros(len(t)), np.zeros(len(t))], 1)
    swing = swing_m * np.stack(
        [np.sin(2 * np.pi * t + phase), np.zeros((len(t), 17)), 0.3 * np.cos(2 * np.pi * t + phase)], -1
    )
    return centre[:, None] + offsets + swing


@pytest.mark.parametrize("true_offset", [-12.0, 9.0])
def test_a_constant_epipolar_offset_does_not_move_the_keypoints_offset(true_offset):
    """Still cameras, a walk in one direction, and view 2's landmarks all 15 px off (a calibration
    error as pose2sim-s00-t02's cameras have): a time shift along the walk would cancel part of
    that offset, which biased real pairs by 2-3 frames. The offset must be the same with and
    without it."""
    rng = np.random.default_rng(4)
    n = 240
    cams1 = np.tile(look_at(np.array([0.0, -3.5, 1.4]), np.array([0.0, 0, 1.0])), (n, 1, 1))
    cams2 = np.tile(look_at(np.array([3.2, -2.0, 1.4]), np.array([0.0, 0, 1.0])), (n, 1, 1))
    kp1 = _view(_straight_walk(np.arange(n, dtype=float), 4), cams1, rng, dropout=0.0)
    kp2 = _view(_straight_walk(np.arange(n) - true_offset, 4), cams2, rng, dropout=0.0)
    clean = keypoint_offset(kp1, kp2, K, cams1, K, cams2, SYNC.min_overlap, SYNC.truncate_px)["offset"]
    kp2[..., 0] += 15.0
    shifted = keypoint_offset(kp1, kp2, K, cams1, K, cams2, SYNC.min_overlap, SYNC.truncate_px)["offset"]
    assert clean == pytest.approx(true_offset, abs=0.4)
    assert shifted == pytest.approx(clean, abs=0.05)


def test_a_rigid_glide_gives_no_confident_offset():
    """Every joint at one constant velocity: a time shift is then a constant epipolar offset per
    joint, which the estimate discounts, so it must say it does not know (the cue decides)."""
    rng = np.random.default_rng(1)
    n = 240
    cams1 = np.tile(look_at(np.array([0.0, -3.5, 1.4]), np.array([0.0, 0, 1.0])), (n, 1, 1))
    cams2 = np.tile(look_at(np.array([3.2, -2.0, 1.4]), np.array([0.0, 0, 1.0])), (n, 1, 1))
    kp1 = _view(_straight_walk(np.arange(n, dtype=float), 1, swing_m=0.0), cams1, rng, dropout=0.0)
    kp2 = _view(_straight_walk(np.arange(n) - 9.0, 1, swing_m=0.0), cams2, rng, dropout=0.0)
    assert keypoint_offset(kp1, kp2, K, cams1, K, cams2, SYNC.min_overlap, SYNC.truncate_px)["confidence"] < 0.05


def test_the_keypoint_speed_baseline_finds_the_offset_of_still_cameras():
    """Pose2Sim's correlation of keypoint speeds, for whole frames, with still cameras."""
    rng = np.random.default_rng(5)
    cams1 = np.tile(look_at(np.array([0.0, -3.5, 1.4]), np.array([0.0, 0, 1.0])), (260, 1, 1))
    cams2 = np.tile(look_at(np.array([3.2, 0.5, 1.4]), np.array([0.0, 0, 1.0])), (240, 1, 1))
    kp1 = _view(_performer(np.arange(260, dtype=float)), cams1, rng)
    kp2 = _view(_performer(np.arange(240) - 17.0), cams2, rng)
    kp2[100:104, :, 2] = 0
    assert abs(speed_offset(kp1, kp2, SYNC.min_overlap)["offset"] - 17.0) <= 1


def test_views_without_a_common_keypoint_are_refused():
    kp, cams = np.zeros((10, 17, 3)), np.tile(np.eye(4), (10, 1, 1))
    with pytest.raises(ValueError, match="too short"):
        keypoint_offset(kp, kp[:1], K, cams, K, cams[:1], SYNC.min_overlap, SYNC.truncate_px)
    with pytest.raises(ValueError, match="no frame where both views see a keypoint"):
        keypoint_offset(kp, kp, K, cams, K, cams, SYNC.min_overlap, SYNC.truncate_px)


def test_per_frame_arrays_are_cut_to_the_synchronised_interval(tmp_path):
    path = tmp_path / "keypoints.npz"
    write_npz(path, keypoints=np.arange(50)[:, None] * np.ones((1, 3)), view_frame_ids=np.arange(50))
    sync = {"start": {"v1": 12, "v2": 3}, "frames": 30}
    cut = read_synchronised(path, ("keypoints", "view_frame_ids"), sync, "v1")
    assert cut["view_frame_ids"].tolist() == list(range(12, 42)) and cut["keypoints"][0, 0] == 12
    with pytest.raises(InputError, match=r"keypoints.npz, field 'keypoints': 50 frames of v1, .* frames 25 to 54"):
        read_synchronised(path, ("keypoints",), {"start": {"v1": 25}, "frames": 30}, "v1")
