"""Rule evaluate: The final cameras, keypoints and body against ground truth: the world-frame
motion metrics, and the 2D detector's error."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...contracts import Body, Cameras, Keypoints2D, Keypoints3D
from ...geometry import projection_matrices
from ...io import read_json, read_npz, write_json
from ...views import VIEWS, read_synchronised
from ...views.frames import sensor_to_upright
from .. import evaluate as metrics

log = logging.getLogger("capture4d")


@dataclass(frozen=True)
class ViewFiles:
    """One view's files: its final cameras, true cameras, view.json and 2D keypoints."""

    cameras: str | Path
    truth_cameras: str | Path
    view: str | Path
    keypoints: str | Path


def _view_figures(
    view: str, files: ViewFiles, sync: dict, truth_sync: dict, truth_keypoints: np.ndarray
) -> tuple[dict, dict, np.ndarray]:
    """A view's camera errors, its 2D detector's errors, and its true projections per synchronised frame."""
    cameras = Cameras.load(files.cameras).c2w
    view_meta = read_json(files.view)
    upright = sensor_to_upright(view_meta["rotate_upright_cw"])
    K = np.asarray(view_meta["K"])
    truth_c2w = read_synchronised(files.truth_cameras, ("c2w",), sync, view)["c2w"] @ upright
    # The 2D detector on whichever recorded frames it was given, against the true keypoints.
    detected = Keypoints2D.load(files.keypoints)
    pixels, inside = metrics.project_truth(
        truth_keypoints,
        read_npz(files.truth_cameras, ("c2w",))["c2w"] @ upright,
        K,
        (view_meta["width"], view_meta["height"]),
        detected.view_frame_ids,
        truth_sync[f"{view}_start"],
    )
    detector = {"backend": str(detected.backend), **metrics.detector_errors(detected.keypoints, pixels, inside)}
    return metrics.camera_errors(cameras, truth_c2w), detector, projection_matrices(K, truth_c2w)


def _keypoint_figures(
    triangulated: Keypoints3D, body: Body, truth: Body, truth_P: np.ndarray, n: int, fps: float
) -> dict:
    """The 3D keypoints against their floor (``metrics.keypoints_against_floor``) and their MPJPE."""
    keypoints3d = triangulated.joints
    found: np.ndarray = np.any(
        triangulated.valid, axis=0
    )  # keypoints the detector gives at all (BlazePose: no small toes)
    coco, feet = found & (np.arange(len(found)) < 17), found & (np.arange(len(found)) >= 17)
    return {
        "keypoints_3d": metrics.keypoints_against_floor(
            {
                "triangulated": keypoints3d[:n],
                "dlt_estimated_cameras": triangulated.joints_dlt[:n],
                "fitted_body": body.keypoints[:n],
            },
            triangulated.keypoints2d[:, :n],
            truth_P[:, :n],
            truth.keypoints[:n],
            found,
            fps,
        ),
        "kp3d_mpjpe_mm": metrics.mpjpe(keypoints3d[:n, coco], truth.keypoints[:n, coco]),  # COCO-17
        "kp3d_feet_mpjpe_mm": metrics.mpjpe(keypoints3d[:n, feet], truth.keypoints[:n, feet]),  # as found
    }


def _motion_figures(body: Body, truth: Body, n: int, fps: float) -> dict:
    """The world-frame motion metrics of the fitted body's first ``n`` frames."""
    joints, truth_joints = body.joints[:n], truth.joints[:n]
    contact = metrics.truth_contact(truth.feet[:n], fps)
    return {
        "feet_contact_points_mm": metrics.mpjpe(body.feet[:n], truth.feet[:n]),
        "mpjpe_mm": metrics.mpjpe(joints, truth_joints),
        "w_mpjpe_mm": metrics.w_mpjpe(joints, truth_joints),
        "wa_mpjpe_mm": metrics.wa_mpjpe(joints, truth_joints),
        "rte_pct": metrics.rte_percent(joints[:, 0], truth_joints[:, 0]),
        "jitter": metrics.jitter_km_s3(joints, fps),
        "jitter_truth": metrics.jitter_km_s3(truth_joints, fps),
        "foot_sliding_mm": metrics.foot_sliding_mm(body.feet[:n], contact),
        "foot_sliding_truth_mm": metrics.foot_sliding_mm(truth.feet[:n], contact),
        # the contact the fit held its feet still on (body.npz's), where the body carries it
        "stance": None if body.contact is None else metrics.stance_agreement(body.contact[:n], contact),
    }


def _detector_and_sync_figures(detector: list[dict], sync: dict, truth_sync: dict) -> dict:
    """The worst view's 2D detector figures (None where no view saw the person or no keypoint was
    found) and the synchronisation's errors in frames."""
    return {
        "kp2d_detection_rate": min(
            (d["detection_rate"] for d in detector if d["detection_rate"] is not None), default=None
        ),
        "kp2d_median_px": max((d["median_px"] for d in detector if d["median_px"] is not None), default=None),
        "kp2d_p90_px": max((d["p90_px"] for d in detector if d["p90_px"] is not None), default=None),
        "sync_offset_err_frames": max(abs(sync["proposal"][v]["start"] - truth_sync[f"{v}_start"]) for v in VIEWS),
        "sync_keypoints_err_frames": abs(
            sync["keypoints"]["offset"] - (truth_sync["v2_start"] - truth_sync["v1_start"])
        ),
        "sheet_sync_err_frames": max(abs(sync["start"][v] - truth_sync[f"{v}_start"]) for v in VIEWS),
    }


def evaluate(
    body_path: str | Path,
    keypoints3d: str | Path,
    views: list[ViewFiles],
    sync_path: str | Path,
    truth_body: str | Path,
    truth_sync_path: str | Path,
    monocular: str | Path | None,
    out: str | Path,
    where: str,
) -> None:
    """The final cameras, keypoints and body against the synthetic capture's ground truth (the
    metrics are ``human.evaluate``'s): write the sequence's evaluation (eval.json) to ``out``;
    ``monocular``: the monocular baseline's evaluation on one view with its comparison table
    (rules/mono.smk), where it ran."""
    sync, truth_sync = read_json(sync_path), read_json(truth_sync_path)
    truth, body, triangulated = Body.load(truth_body), Body.load(body_path), Keypoints3D.load(keypoints3d)
    n = min(len(truth.joints), len(body.joints))  # the truth ends with the performance
    result: dict = {"frames_evaluated": n, "views": {}, "keypoints_2d": {}}
    truth_P = []
    for view, files in zip(VIEWS, views):
        result["views"][view], result["keypoints_2d"][view], P = _view_figures(
            view, files, sync, truth_sync, truth.keypoints
        )
        truth_P.append(P)
    result["cam_center_err_m"] = max(v["centre_median_m"] for v in result["views"].values())
    result["cam_rot_err_deg"] = max(v["rotation_median_deg"] for v in result["views"].values())
    result.update(_keypoint_figures(triangulated, body, truth, np.stack(truth_P), n, sync["fps"]))
    result.update(_motion_figures(body, truth, n, sync["fps"]))
    result.update(_detector_and_sync_figures(list(result["keypoints_2d"].values()), sync, truth_sync))
    if monocular:
        result["monocular"] = read_json(monocular)
    log.info("%s: %s", where, result)
    write_json(out, result)
