"""The monocular result against ground truth with the two-view branch's metrics, and the
side-by-side table of both (as the paper's comparison)."""

from __future__ import annotations

import numpy as np

from ..human import evaluate as metrics

# (eval.json key, what it is): the figures the table compares, lower is better for each.
COMPARED = (
    ("w_mpjpe_mm", "W-MPJPE (mm)"),
    ("wa_mpjpe_mm", "WA-MPJPE (mm)"),
    ("mpjpe_mm", "MPJPE, world (mm)"),
    ("rte_pct", "RTE (% of path)"),
    ("jitter", "jitter (km/s^3)"),
    ("foot_sliding_mm", "foot sliding (mm)"),
    ("cam_center_err_m", "camera centre, median (m)"),
    ("cam_rot_err_deg", "camera rotation, median (deg)"),
)


def motion_metrics(
    joints: np.ndarray, feet: np.ndarray, truth_joints: np.ndarray, truth_feet: np.ndarray, fps: float
) -> dict[str, float]:
    """W-MPJPE, WA-MPJPE, MPJPE, RTE, jitter and foot sliding of world joints (T, 24, 3) and
    foot contact points (T, 4, 3), over the frames both have."""
    n = min(len(joints), len(truth_joints))
    joints, truth_joints, feet, truth_feet = joints[:n], truth_joints[:n], feet[:n], truth_feet[:n]
    return {
        "frames_evaluated": n,
        "mpjpe_mm": metrics.mpjpe(joints, truth_joints),
        "w_mpjpe_mm": metrics.w_mpjpe(joints, truth_joints),
        "wa_mpjpe_mm": metrics.wa_mpjpe(joints, truth_joints),
        "rte_pct": metrics.rte_percent(joints[:, 0], truth_joints[:, 0]),
        "jitter": metrics.jitter_km_s3(joints, fps),
        "foot_sliding_mm": metrics.foot_sliding_mm(feet, metrics.truth_contact(truth_feet, fps)),
    }


def camera_metrics(c2w: np.ndarray, truth_c2w: np.ndarray) -> dict[str, float]:
    """The monocular view's camera errors, under the two-view branch's key names."""
    errors = metrics.camera_errors(c2w, truth_c2w)
    return {**errors, "cam_center_err_m": errors["centre_median_m"], "cam_rot_err_deg": errors["rotation_median_deg"]}


def view_metrics(
    c2w: np.ndarray, joints: np.ndarray, feet: np.ndarray, truth_c2w: np.ndarray, truth_joints, truth_feet, fps: float
) -> dict:
    """One view's camera errors and the body's motion metrics (``camera_metrics``, ``motion_metrics``)."""
    return {**camera_metrics(c2w, truth_c2w), **motion_metrics(joints, feet, truth_joints, truth_feet, fps)}


def side_by_side(two_view: dict, monocular: dict) -> list[dict]:
    """Rows of the comparison: metric, two-view, monocular, and their ratio, both on the same view
    (``view_metrics``)."""
    rows = []
    for key, name in COMPARED:
        a, b = two_view.get(key), monocular.get(key)
        ratio = b / a if a and b is not None else None
        rows.append({"metric": name, "key": key, "two_view": a, "monocular": b, "ratio": ratio})
    return rows
