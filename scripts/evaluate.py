"""Rule evaluate: the sequence's figures against ground truth."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

import numpy as np

from capture4d.contracts import Cameras
from capture4d.geometry import projection_matrices
from capture4d.human import evaluate as metrics
from capture4d.io import read_json, read_npz, write_json
from capture4d.logs import run_stage
from capture4d.mono.evaluate import side_by_side
from capture4d.views import VIEWS, read_synchronised
from capture4d.views.frames import sensor_to_upright


def _view_figures(
    view: str,
    cams_path: str,
    truth_path: str,
    meta_path: str,
    keypoints_path: str,
    sync: dict,
    truth_sync: dict,
    truth_keypoints: np.ndarray,
) -> tuple[dict, dict, np.ndarray]:
    """A view's camera errors, its 2D detector's errors, and its true projections per synchronised frame."""
    cameras = Cameras.load(cams_path).c2w
    view_meta = read_json(meta_path)
    upright = sensor_to_upright(view_meta["rotate_upright_cw"])
    K = np.asarray(view_meta["K"])
    truth_c2w = read_synchronised(truth_path, ("c2w",), sync, view)["c2w"] @ upright
    # The 2D detector on whichever recorded frames it was given, against the true keypoints.
    detected = read_npz(keypoints_path, ("keypoints", "view_frame_ids", "backend"))
    pixels, inside = metrics.project_truth(
        truth_keypoints,
        read_npz(truth_path, ("c2w",))["c2w"] @ upright,
        K,
        (view_meta["width"], view_meta["height"]),
        detected["view_frame_ids"],
        truth_sync[f"{view}_start"],
    )
    detector = {"backend": str(detected["backend"]), **metrics.detector_errors(detected["keypoints"], pixels, inside)}
    return metrics.camera_errors(cameras, truth_c2w), detector, projection_matrices(K, truth_c2w)


def main():
    w = snakemake.wildcards
    sync = read_json(snakemake.input.sync)
    truth_sync = read_json(snakemake.input.truth_sync)
    truth = read_npz(snakemake.input.truth_body, ("joints", "keypoints", "feet", "transl"))
    body = read_npz(snakemake.input.body, ("joints", "keypoints", "feet"))
    triangulated = read_npz(snakemake.input.keypoints3d, ("joints", "joints_dlt", "valid", "keypoints2d"))
    keypoints3d = triangulated["joints"]
    found = triangulated["valid"].any(0)  # keypoints the detector gives at all (BlazePose: no small toes)
    n = min(len(truth["joints"]), len(body["joints"]))  # the truth ends with the performance
    truth_P = []
    fps = sync["fps"]
    result = {"frames_evaluated": n, "views": {}, "keypoints_2d": {}}
    for view, *paths in zip(
        VIEWS, snakemake.input.cameras, snakemake.input.truth_cameras, snakemake.input.views, snakemake.input.keypoints
    ):
        result["views"][view], result["keypoints_2d"][view], P = _view_figures(
            view, *paths, sync, truth_sync, truth["keypoints"]
        )
        truth_P.append(P)
    detector = result["keypoints_2d"].values()
    result["cam_center_err_m"] = max(v["centre_median_m"] for v in result["views"].values())
    result["cam_rot_err_deg"] = max(v["rotation_median_deg"] for v in result["views"].values())
    joints, truth_joints = body["joints"][:n], truth["joints"][:n]
    contact = metrics.truth_contact(truth["feet"][:n], fps)
    result["keypoints_3d"] = metrics.keypoints_against_floor(
        {
            "triangulated": keypoints3d[:n],
            "dlt_estimated_cameras": triangulated["joints_dlt"][:n],
            "fitted_body": body["keypoints"][:n],
        },
        triangulated["keypoints2d"][:, :n],
        np.stack(truth_P)[:, :n],
        truth["keypoints"][:n],
        found,
    )
    coco, feet = found & (np.arange(len(found)) < 17), found & (np.arange(len(found)) >= 17)
    result.update(
        kp3d_mpjpe_mm=metrics.mpjpe(keypoints3d[:n, coco], truth["keypoints"][:n, coco]),  # COCO-17
        kp3d_feet_mpjpe_mm=metrics.mpjpe(keypoints3d[:n, feet], truth["keypoints"][:n, feet]),  # as found
        feet_contact_points_mm=metrics.mpjpe(body["feet"][:n], truth["feet"][:n]),
        mpjpe_mm=metrics.mpjpe(joints, truth_joints),
        w_mpjpe_mm=metrics.w_mpjpe(joints, truth_joints),
        wa_mpjpe_mm=metrics.wa_mpjpe(joints, truth_joints),
        rte_pct=metrics.rte_percent(joints[:, 0], truth_joints[:, 0]),
        jitter=metrics.jitter_km_s3(joints, fps),
        jitter_truth=metrics.jitter_km_s3(truth_joints, fps),
        foot_sliding_mm=metrics.foot_sliding_mm(body["feet"][:n], contact),
        foot_sliding_truth_mm=metrics.foot_sliding_mm(truth["feet"][:n], contact),
        # the worst view's (None where no view saw the person or no keypoint was found)
        kp2d_detection_rate=min(
            (d["detection_rate"] for d in detector if d["detection_rate"] is not None), default=None
        ),
        kp2d_median_px=max((d["median_px"] for d in detector if d["median_px"] is not None), default=None),
        kp2d_p90_px=max((d["p90_px"] for d in detector if d["p90_px"] is not None), default=None),
        sync_offset_err_frames=max(abs(sync["proposal"][v]["start"] - truth_sync[f"{v}_start"]) for v in VIEWS),
        sync_keypoints_err_frames=abs(sync["keypoints"]["offset"] - (truth_sync["v2_start"] - truth_sync["v1_start"])),
        sheet_sync_err_frames=max(abs(sync["start"][v] - truth_sync[f"{v}_start"]) for v in VIEWS),
    )
    if snakemake.input.get("monocular"):  # the monocular baseline on one view, side by side (rules/mono.smk)
        monocular = read_json(snakemake.input.monocular)
        result["monocular"] = {**monocular, "table": side_by_side(result, monocular)}
    logging.getLogger("capture4d").info("%s/%s: %s", w.scene, w.sequence, result)
    write_json(snakemake.output[0], result)


run_stage(snakemake.log[0], main)
