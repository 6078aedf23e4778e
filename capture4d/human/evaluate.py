"""World-frame motion metrics against ground truth (as in WHAM/GVHMR and the release's
evaluation code), camera errors, and synchronisation error.

- W-MPJPE: per chunk of 100 frames, a similarity fitted on the chunk's first two frames
  aligns the prediction, then the mean joint error over the chunk.
- WA-MPJPE: the same with the similarity fitted on the whole chunk.
- RTE: root trajectory error after a rigid alignment of the whole sequence, in % of the
  true root path length.
- Jitter: mean norm of the third finite difference of joint positions, km/s^3.
- Foot sliding: mean displacement per frame (mm) of foot contact points on frames where
  the true foot point is in contact (within 2 cm of the ground and moving slower than
  0.1 m/s in the truth); and how much of that true contact the fit held still (its stance
  from the keypoints), with how much of what it held was true contact.
- 2D detector error: the detected keypoints against the true keypoints projected with the
  true cameras, per view (median and p90 in pixels, the detection rate, per joint group).
- 3D keypoints against their floor: the triangulated keypoints, the fitted body's keypoints and
  a per-frame weighted DLT of the same 2D keypoints through the true cameras (what a method
  adds over plain triangulation), on the keypoints the detector finds at all (BlazePose has no
  small toes: a keypoint never seen is filled, not measured). Each error is also split into its
  part that is the same in every frame in the body's own frame (the detector placing a
  landmark elsewhere than the truth's definition, e.g. BlazePose's hips: no triangulation
  removes it) and the rest, and of the rest the part that changes within ``FAST_S`` (jitter, a
  wrong detection in a frame or two: what a temporal prior removes); what changes more slowly
  is the detector placing a landmark differently as the pose changes, which two views cannot
  see either.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.ndimage import uniform_filter1d

from ..body.skeleton import KEYPOINTS
from ..geometry import dlt, project, rotation_angle_deg, umeyama

CHUNK = 100
FAST_S = 1 / 6  # an error that changes within this (5 frames at 30 fps) is "fast"
# Joint groups of the KEYPOINTS layout for the detector's 2D error.
KEYPOINT_GROUPS = {
    "face": KEYPOINTS[:5],
    "arms": KEYPOINTS[5:11],
    "hips": KEYPOINTS[11:13],
    "legs": KEYPOINTS[13:17],
    "feet": KEYPOINTS[17:],
}


def _align(pred: np.ndarray, fit_pred: np.ndarray, fit_truth: np.ndarray, with_scale: bool = True) -> np.ndarray:
    """``pred`` moved by the similarity that takes ``fit_pred`` to ``fit_truth`` (NaN points left out of the fit)."""
    source, target = fit_pred.reshape(-1, 3), fit_truth.reshape(-1, 3)
    finite = np.isfinite(source).all(1) & np.isfinite(target).all(1)
    s, r, t = umeyama(source[finite], target[finite], with_scale)
    return s * pred @ r.T + t


def w_mpjpe(pred: np.ndarray, truth: np.ndarray) -> float:
    errors = []
    for start in range(0, len(pred), CHUNK):
        p, g = pred[start : start + CHUNK], truth[start : start + CHUNK]
        if len(p) < 2:
            continue
        errors.append(np.linalg.norm(_align(p, p[:2], g[:2]) - g, axis=-1).ravel())
    return float(np.nanmean(np.concatenate(errors)) * 1000)


def wa_mpjpe(pred: np.ndarray, truth: np.ndarray) -> float:
    errors = []
    for start in range(0, len(pred), CHUNK):
        p, g = pred[start : start + CHUNK], truth[start : start + CHUNK]
        errors.append(np.linalg.norm(_align(p, p, g) - g, axis=-1).ravel())
    return float(np.nanmean(np.concatenate(errors)) * 1000)


def mpjpe(pred: np.ndarray, truth: np.ndarray) -> float:
    """Mean joint error (mm); NaN points (a joint no two views saw) are left out."""
    return float(np.nanmean(np.linalg.norm(pred - truth, axis=-1)) * 1000)


def rte_percent(pred_root: np.ndarray, truth_root: np.ndarray) -> float:
    aligned = _align(pred_root, pred_root, truth_root, with_scale=False)
    length = np.linalg.norm(np.diff(truth_root, axis=0), axis=1).sum()
    return float(np.linalg.norm(aligned - truth_root, axis=1).mean() / max(length, 1e-9) * 100)


def jitter_km_s3(joints: np.ndarray, fps: float) -> float:
    if len(joints) < 4:
        return 0.0
    third = joints[3:] - 3 * joints[2:-1] + 3 * joints[1:-2] - joints[:-3]
    return float(np.linalg.norm(third, axis=-1).mean() * fps**3 / 1000)


def truth_contact(
    feet: np.ndarray, fps: float, height_m: float = 0.02, speed_m_s: float = 0.1, ground: np.ndarray | None = None
) -> np.ndarray:
    """(T-1, P) contact of true foot points between consecutive frames."""
    base = 0.0 if ground is None else ground
    low = feet[..., 2] - base < height_m
    speed = np.linalg.norm(np.diff(feet, axis=0), axis=-1) * fps
    return low[1:] & low[:-1] & (speed < speed_m_s)


def foot_sliding_mm(pred_feet: np.ndarray, contact: np.ndarray) -> float:
    step = np.linalg.norm(np.diff(pred_feet, axis=0), axis=-1)
    return float(step[contact].mean() * 1000) if contact.any() else 0.0


def stance_agreement(held: np.ndarray, truth_pairs: np.ndarray) -> dict:
    """The foot contact a fit held still (T, P) against the true contact between consecutive frames
    (T-1, P; ``truth_contact``): a frame is truly in contact when either of its pairs is. The share
    of true contact frames it held (``recall``) and of held frames truly in contact (``precision``),
    over all foot points; None where there is nothing to count."""
    truth = np.zeros(held.shape, bool)
    truth[1:] |= truth_pairs
    truth[:-1] |= truth_pairs
    return contact_recall_precision(held, truth)


def contact_recall_precision(found: np.ndarray, truth: np.ndarray) -> dict:
    """Foot contact ``found`` against ``truth`` (same shape, per frame and point): the share of
    ``truth`` found (``recall``) and of ``found`` in ``truth`` (``precision``); None where there
    is nothing to count."""
    both = int((found & truth).sum())
    return {
        "recall": both / int(truth.sum()) if truth.any() else None,
        "precision": both / int(found.sum()) if found.any() else None,
    }


def camera_errors(pred_c2w: np.ndarray, truth_c2w: np.ndarray) -> dict:
    centre = np.linalg.norm(pred_c2w[:, :3, 3] - truth_c2w[:, :3, 3], axis=1)
    rotation = rotation_angle_deg(pred_c2w[:, :3, :3], truth_c2w[:, :3, :3])
    return {
        "centre_median_m": float(np.median(centre)),
        "centre_max_m": float(centre.max()),
        "rotation_median_deg": float(np.median(rotation)),
        "rotation_max_deg": float(rotation.max()),
    }


def project_truth(
    keypoints: np.ndarray, c2w: np.ndarray, K: np.ndarray, size: tuple[int, int], view_frame_ids: np.ndarray, start: int
) -> tuple[np.ndarray, np.ndarray]:
    """The true keypoints (T, J, 3, world, per frame of the performance) seen in a view's recorded
    frames ``view_frame_ids``: pixels (N, J, 2) and whether each lies in the image (N, J).

    ``c2w`` (F, 4, 4) are the true upright cameras per recorded frame and ``start`` the recorded
    frame at which the performance begins; before it and after its end the performer holds the
    first and the last pose (as the demo renders them).
    """
    frames = np.asarray(view_frame_ids, int)
    index = np.clip(frames - start, 0, len(keypoints) - 1)
    pixels = np.zeros((len(frames), keypoints.shape[1], 2))
    inside = np.zeros((len(frames), keypoints.shape[1]), bool)
    width, height = size
    for n, (f, t) in enumerate(zip(frames, index)):
        pixels[n], depth = project(keypoints[t], K, c2w[f])
        inside[n] = (
            (depth > 0.1)
            & (pixels[n, :, 0] >= 0)
            & (pixels[n, :, 0] < width)
            & (pixels[n, :, 1] >= 0)
            & (pixels[n, :, 1] < height)
        )
    return pixels, inside


def _spread(errors: np.ndarray) -> dict:
    if not len(errors):
        return {"median_px": None, "p90_px": None}
    return {"median_px": float(np.median(errors)), "p90_px": float(np.percentile(errors, 90))}


def detector_errors(detected: np.ndarray, truth_px: np.ndarray, inside: np.ndarray) -> dict:
    """A 2D detector's keypoints (N, J, 3: x, y, confidence; confidence 0 is missing) against the
    true pixels (N, J, 2). A frame counts toward the detection rate when at least half of the true
    keypoints lie in the image; the errors cover every detected keypoint whose truth is in the image."""
    found = detected[..., 2] > 0
    in_view = inside.mean(1) >= 0.5
    error = np.linalg.norm(detected[..., :2] - truth_px, axis=-1)
    counted = found & inside
    result = {
        "frames": int(len(detected)),
        "frames_in_view": int(in_view.sum()),
        "detection_rate": float(found[in_view].any(1).mean()) if in_view.any() else None,
        "keypoints_found": float(found[inside].mean()) if inside.any() else None,
        **_spread(error[counted]),
        "groups": {},
    }
    for group, names in KEYPOINT_GROUPS.items():
        columns = [KEYPOINTS.index(name) for name in names]
        result["groups"][group] = _spread(error[:, columns][counted[:, columns]])
    return result


def keypoint_errors(points: np.ndarray, truth: np.ndarray) -> dict:
    """3D keypoints (T, J, 3) against the truth: world MPJPE, its median and p90, W-MPJPE (mm),
    and the share of joint-frames with a point (NaN is a joint no two views saw)."""
    error = np.linalg.norm(points - truth, axis=-1) * 1000
    finite = np.isfinite(error)
    return {
        "mpjpe_mm": float(error[finite].mean()),
        "median_mm": float(np.median(error[finite])),
        "p90_mm": float(np.percentile(error[finite], 90)),
        "w_mpjpe_mm": w_mpjpe(points, truth),
        "coverage": float(finite.mean()),
    }


def _body_frames(truth: np.ndarray) -> np.ndarray:
    """(T, 3, 3) world-to-body rotations from the true hips: x from the left to the right hip
    (horizontal), z up, y forward."""
    across = truth[:, KEYPOINTS.index("right_hip")] - truth[:, KEYPOINTS.index("left_hip")]
    across = across * [1.0, 1.0, 0.0]
    across /= np.linalg.norm(across, axis=-1, keepdims=True)
    up = np.broadcast_to([0.0, 0.0, 1.0], across.shape)
    return np.stack([across, np.cross(up, across), up], 1)


def fast_window_frames(fps: float) -> int:
    """The frames (odd, centred on its frame) of a running mean over ``FAST_S`` at ``fps``."""
    return max(1, round(FAST_S * fps)) | 1


def error_parts(errors: np.ndarray, fps: float) -> dict:
    """Error vectors (T, J, 3; NaN where a joint-frame is not measured) at ``fps`` split in parts:
    ``constant`` (J, 3), each joint's mean error vector (the part that is the same in every frame);
    ``varying`` (T, J, 3), the error less it; ``fast`` (T, J, 3), the varying part less its running
    mean over ``FAST_S`` (over the measured frames within that time: the part a temporal prior can
    remove). In whichever frame ``errors`` are given: eval.json takes them in the body's frame,
    ``bench/realdata.py`` in the world's (its cameras' calibration offsets are constant there)."""
    constant = np.nanmean(errors, axis=0)
    varying = errors - constant
    window = fast_window_frames(fps)
    seen = np.isfinite(varying).astype(float)  # a running mean over the frames that have a point
    with np.errstate(invalid="ignore", divide="ignore"):
        slow = uniform_filter1d(np.nan_to_num(varying), window, axis=0, mode="nearest") / uniform_filter1d(
            seen, window, axis=0, mode="nearest"
        )
    return {"constant": constant, "varying": varying, "fast": varying - slow}


def error_parts_mm(points: np.ndarray, truth: np.ndarray, frames: np.ndarray, fps: float) -> dict:
    """Errors (T, J, 3) in the body ``frames`` (T, 3, 3), split by ``error_parts``: ``constant_mm``,
    the mean over joints of each joint's mean error vector (the part that is the same in every
    frame); ``varying_mm``, the mean remaining error; ``fast_mm``, the mean of what remains of that
    after its running mean over ``FAST_S`` (the part a temporal prior can remove)."""
    parts = error_parts(np.einsum("tik,tjk->tji", frames, points - truth), fps)
    constant, varying, fast = parts["constant"], parts["varying"], parts["fast"]
    return {
        "constant_mm": float(np.nanmean(np.linalg.norm(constant, axis=-1)) * 1000),
        "varying_mm": float(np.nanmean(np.linalg.norm(varying, axis=-1)) * 1000),
        "fast_mm": float(np.nanmean(np.linalg.norm(fast, axis=-1)) * 1000),
    }


def keypoints_against_floor(
    estimates: dict[str, np.ndarray],
    keypoints2d: np.ndarray,
    truth_P: np.ndarray,
    truth: np.ndarray,
    found: np.ndarray,
    fps: float,
) -> dict:
    """Each of ``estimates`` (name -> (T, J, 3) keypoints) and the floor, a per-frame weighted DLT
    of the same 2D keypoints (V, T, J, 3: x, y, confidence) through the true projections
    ``truth_P`` (V, T, 3, 4), against the truth (T, J, 3) on the keypoints ``found`` (J,) by the
    detector (``fps``: the frame rate); with each estimate's W-MPJPE, median, varying and fast
    part as a ratio of the floor's."""
    floor = dlt(truth_P, keypoints2d[..., :2], keypoints2d[..., 2])
    frames = _body_frames(truth)

    def errors_of(points):
        return keypoint_errors(points[:, found], truth[:, found]) | error_parts_mm(
            points[:, found], truth[:, found], frames, fps
        )

    report: dict[str, Any] = {
        "keypoints": [name for name, f in zip(KEYPOINTS, found) if f],
        "dlt_true_cameras": errors_of(floor),
    }
    for name, points in estimates.items():
        errors = errors_of(points)
        errors["w_mpjpe_to_floor"] = errors["w_mpjpe_mm"] / report["dlt_true_cameras"]["w_mpjpe_mm"]
        errors["median_to_floor"] = errors["median_mm"] / report["dlt_true_cameras"]["median_mm"]
        errors["varying_to_floor"] = errors["varying_mm"] / report["dlt_true_cameras"]["varying_mm"]
        errors["fast_to_floor"] = errors["fast_mm"] / report["dlt_true_cameras"]["fast_mm"]
        report[name] = errors
    return report
