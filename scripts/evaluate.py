"""Rule evaluate: the sequence's figures against ground truth."""
import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

import numpy as np

from capture4d.human import evaluate as metrics
from capture4d.io import read_json, read_npz, write_json
from capture4d.logs import run_stage
from capture4d.mono.evaluate import side_by_side
from capture4d.views import VIEWS, read_synchronised
from capture4d.views.frames import sensor_to_upright


def main():
    w = snakemake.wildcards
    sync = read_json(snakemake.input.sync)
    truth_sync = read_json(snakemake.input.truth_sync)
    truth = read_npz(snakemake.input.truth_body, ("joints", "keypoints", "feet", "transl"))
    body = read_npz(snakemake.input.body, ("joints", "feet"))
    keypoints3d = read_npz(snakemake.input.keypoints3d, ("joints",))["joints"]
    n = min(len(truth["joints"]), len(body["joints"]))  # the truth ends with the performance
    fps = sync["fps"]
    result = {"frames_evaluated": n, "views": {}, "keypoints_2d": {}}
    for view, cams_path, truth_path, meta_path, keypoints_path in zip(
            VIEWS, snakemake.input.cameras, snakemake.input.truth_cameras, snakemake.input.views,
            snakemake.input.keypoints):
        cameras = read_npz(cams_path, ("c2w",))["c2w"]
        view_meta = read_json(meta_path)
        upright = sensor_to_upright(view_meta["rotate_upright_cw"])
        truth_c2w = read_synchronised(truth_path, ("c2w",), sync, view)["c2w"] @ upright
        result["views"][view] = metrics.camera_errors(cameras, truth_c2w)
        # The 2D detector on whichever recorded frames it was given, against the true keypoints.
        detected = read_npz(keypoints_path, ("keypoints", "view_frame_ids", "backend"))
        pixels, inside = metrics.project_truth(truth["keypoints"], read_npz(truth_path, ("c2w",))["c2w"] @ upright,
                                               np.asarray(view_meta["K"]), (view_meta["width"], view_meta["height"]),
                                               detected["view_frame_ids"], truth_sync[f"{view}_start"])
        result["keypoints_2d"][view] = {"backend": str(detected["backend"]),
                                        **metrics.detector_errors(detected["keypoints"], pixels, inside)}
    detector = result["keypoints_2d"].values()
    result["cam_center_err_m"] = max(v["centre_median_m"] for v in result["views"].values())
    result["cam_rot_err_deg"] = max(v["rotation_median_deg"] for v in result["views"].values())
    joints, truth_joints = body["joints"][:n], truth["joints"][:n]
    contact = metrics.truth_contact(truth["feet"][:n], fps)
    result.update(
        kp3d_mpjpe_mm=metrics.mpjpe(keypoints3d[:n, :17], truth["keypoints"][:n, :17]),  # COCO-17
        kp3d_feet_mpjpe_mm=metrics.mpjpe(keypoints3d[:n, 17:], truth["keypoints"][:n, 17:]),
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
        kp2d_detection_rate=min((d["detection_rate"] for d in detector if d["detection_rate"] is not None),
                                default=None),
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
