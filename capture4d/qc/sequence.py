"""QC of one sequence: the numbers behind its figures, pass/warn checks, and the figures themselves.

Reprojection errors count keypoints at least ``min_keypoint_conf`` confident. Fitted joints
(keypoints of the aligned body) are seen by the aligned cameras; triangulated joints by the
refined cameras they were triangulated with. Both are measured against the 2D keypoints
the triangulation kept (left/right swaps repaired). Foot sliding is measured on the stance
frames found from the triangulated keypoints (``capture4d.human.stance``), not on the
fit's own contact frames: a fit whose feet slide cannot grade itself.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from ..body.skeleton import KEYPOINTS
from ..human.stance import foot_contact
from ..settings import Qc
from . import figures
from ..geometry import reprojection_px
from .metrics import FOOT_POINTS, check, foot_sliding_mm, path_length_m


def _summary(values: np.ndarray) -> dict:
    """Median, 95th percentile and mean of the finite values; None where there are none."""
    values = values[np.isfinite(values)]
    if not len(values):
        return {"median": None, "p95": None, "mean": None}
    return {"median": float(np.median(values)), "p95": float(np.percentile(values, 95)), "mean": float(values.mean())}


def _registration(registrations: dict, settings: Qc, path) -> tuple[dict, dict]:
    views = list(registrations)
    numbers = {
        view: {
            key: report[key]
            for key in ("registered_ratio", "reprojection_px_registered_median", "reprojection_px_trajectory_median")
        }
        for view, report in registrations.items()
    }
    figures.registration(
        path,
        views,
        np.array([numbers[v]["registered_ratio"] for v in views]),
        {
            label: np.array([numbers[v][key] for v in views])
            for label, key in (
                ("registered frames", "reprojection_px_registered_median"),
                ("whole trajectory", "reprojection_px_trajectory_median"),
            )
        },
        settings.min_registered_ratio,
        settings.max_registration_px,
    )
    checks = {}
    for view in views:
        checks[f"registered_ratio_{view}"] = check(
            numbers[view]["registered_ratio"], settings.min_registered_ratio, at_most=False
        )
        checks[f"registration_px_{view}"] = check(
            numbers[view]["reprojection_px_trajectory_median"], settings.max_registration_px, at_most=True
        )
    return numbers, checks


def _keypoints(
    keypoints3d: dict, cameras: dict, aligned_cameras: dict, body: dict, fps: float, settings: Qc, path
) -> tuple[dict, dict]:
    views = list(cameras)
    observed = keypoints3d["keypoints2d"]  # (V, T, 23, 3)
    fitted = np.stack(
        [
            reprojection_px(body["keypoints"], aligned_cameras[v]["K"], aligned_cameras[v]["c2w"], observed[i])
            for i, v in enumerate(views)
        ]
    )
    triangulated = np.stack(
        [
            reprojection_px(keypoints3d["joints"], cameras[v]["K"], cameras[v]["c2w"], observed[i])
            for i, v in enumerate(views)
        ]
    )
    confidence = observed[..., 2]
    trusted = confidence >= settings.min_keypoint_conf
    figures.keypoints(
        path,
        views,
        list(KEYPOINTS),
        fps,
        confidence,
        fitted,
        triangulated,
        settings.min_keypoint_conf,
        settings.max_reprojection_px,
    )
    numbers: dict[str, dict] = {}
    checks: dict[str, dict] = {}
    for i, view in enumerate(views):
        fitted_trusted = np.where(trusted[i], fitted[i], np.nan)
        numbers[view] = {
            "confident_fraction": float(trusted[i].mean()),
            "confidence_per_joint": dict(zip(KEYPOINTS, confidence[i].mean(0).tolist())),
            "fitted_px": _summary(fitted_trusted),
            "triangulated_px": _summary(triangulated[i][trusted[i]]),
            "fitted_px_per_joint": dict(zip(KEYPOINTS, [_summary(column)["median"] for column in fitted_trusted.T])),
        }
        checks[f"reprojection_px_{view}"] = check(
            numbers[view]["fitted_px"]["median"], settings.max_reprojection_px, at_most=True
        )
    return numbers, checks


def _fit(report: dict, path) -> dict:
    """The fit's losses per stage and its final terms, from its report (capture4d.human.fit_body)."""
    stages, terms = report["stages"], report["terms"]
    figures.fit_losses(
        path,
        list(stages),
        np.array([s["start"] for s in stages.values()]),
        np.array([s["end"] for s in stages.values()]),
        list(terms),
        np.array(list(terms.values())),
    )
    return {"stages": stages, "terms": terms}


def _feet(body: dict, stance: np.ndarray, fps: float, settings: Qc, path) -> tuple[dict, dict]:
    """The fitted feet's sliding on the ``stance`` frames (T, 4) found from the 3D keypoints."""
    sliding = foot_sliding_mm(body["feet"], stance)
    figures.feet(path, list(FOOT_POINTS), fps, stance, sliding, settings.max_foot_sliding_mm)
    numbers = {
        "contact_ratio": dict(zip(FOOT_POINTS, stance.mean(0).tolist())),
        "sliding_mm_per_frame": _summary(sliding),
    }
    checks = {
        "foot_sliding_mm": check(numbers["sliding_mm_per_frame"]["mean"], settings.max_foot_sliding_mm, at_most=True)
    }
    return numbers, checks


def _trajectories(aligned_cameras: dict, body: dict, heightmap: dict, markers: dict, fps: float, path) -> dict:
    camera_paths = {view: camera["c2w"][:, :3, 3] for view, camera in aligned_cameras.items()}
    pelvis = body["joints"][:, 0]
    figures.top_view(
        path,
        heightmap["height"],
        heightmap["x"],
        heightmap["y"],
        float(heightmap["cell_m"]),
        {view: xyz[:, :2] for view, xyz in camera_paths.items()},
        pelvis[:, :2],
        {name: np.asarray(xyz)[:2] for name, xyz in markers.items()},
    )
    return {
        "cameras": {view: path_length_m(xyz, fps) for view, xyz in camera_paths.items()},
        "human": path_length_m(pelvis, fps),
    }


def _sync_checks(sync: dict, settings: Qc) -> dict:
    return {
        f"sync_disagreement_frames_{view}": check(abs(frames), settings.max_sync_disagreement_frames, at_most=True)
        for view, frames in sync["disagreement_frames"].items()
    }


def _contact_checks(contact: dict, settings: Qc) -> dict:
    """The feet-to-marker residual of the result that was kept (none when alignment was skipped)."""
    if contact["status"] == "skipped":
        return {}
    kept = contact["residual_after_m"] if contact["status"] == "aligned" else contact["residual_before_m"]
    return {"contact_residual_m": check(kept, settings.max_contact_residual_m, at_most=True)}


def sequence_qc(
    registrations: dict,
    cameras: dict,
    aligned_cameras: dict,
    keypoints3d: dict,
    body: dict,
    fit_report: dict,
    sync: dict,
    contact: dict,
    heightmap: dict,
    settings: Qc,
    figure_paths: dict,
) -> dict:
    """Draw the figures named in ``figure_paths`` (registration, keypoints, fit_losses, feet, top_view)
    and return the QC report. Per-view arguments are dicts keyed by view; npz contents as dicts of arrays
    (``Body.as_dict()`` and the like); ``fit_report`` the fit's report (fit.json)."""
    fps = float(sync["fps"])
    stance_frames = foot_contact(keypoints3d["joints"], fps, heightmap, keypoints3d["valid"], settings.stance)
    registration, registration_checks = _registration(registrations, settings, figure_paths["registration"])
    keypoint_numbers, keypoint_checks = _keypoints(
        keypoints3d, cameras, aligned_cameras, body, fps, settings, figure_paths["keypoints"]
    )
    feet_numbers, feet_checks = _feet(body, stance_frames, fps, settings, figure_paths["feet"])
    markers = {name: marker["position"] for name, marker in contact["markers"].items()}
    checks = {
        **registration_checks,
        **keypoint_checks,
        **feet_checks,
        **_sync_checks(sync, settings),
        **_contact_checks(contact, settings),
    }
    return {
        "frames": sync["frames"],
        "fps": fps,
        "duration_s": sync["frames"] / fps,
        "registration": registration,
        "keypoints": keypoint_numbers,
        "fit": _fit(fit_report, figure_paths["fit_losses"]),
        "feet": feet_numbers,
        "trajectory_length_m": _trajectories(aligned_cameras, body, heightmap, markers, fps, figure_paths["top_view"]),
        "sync": {
            "start": sync["start"],
            "proposal": sync["proposal"],
            "disagreement_frames": sync["disagreement_frames"],
        },
        "contact": {key: contact.get(key) for key in ("status", "residual_before_m", "residual_after_m")},
        "thresholds": {key: value for key, value in asdict(settings).items() if key != "stance"},
        "checks": checks,
        "status": "warn" if any(c["flag"] == "warn" for c in checks.values()) else "pass",
    }
