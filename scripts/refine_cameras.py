"""Rule refine_cameras: both phones' cameras in the scene world, refined together."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

import numpy as np

from capture4d.contracts import Cameras, Keypoints2D
from capture4d.io import read_json, read_npz, write_json
from capture4d.logs import run_stage
from capture4d.views import VIEWS, read_synchronised
from capture4d.views.register import ViewFit, refine_cameras


def _fit(path, sync: dict, view: str, fps: float) -> ViewFit:
    """One view's registration (per raw frame) cut to the synchronised interval: frame
    numbers and the drift knots' times count from the interval's first frame."""
    data = read_npz(path, ("phone_c2w", "K", "point_frame", "points2D", "points3D"))
    start, count = sync["start"][view], sync["frames"]
    inside = (data["point_frame"] >= start) & (data["point_frame"] < start + count)
    frame = data["point_frame"] - start
    details = {
        int(f): {
            "points2D": data["points2D"][inside & (frame == f)],
            "points3D": data["points3D"][inside & (frame == f)],
        }
        for f in np.unique(frame[inside])
    }
    parameters = {k[4:]: data[k] for k in data if k.startswith("fit_")}
    parameters["scale"], parameters["yaw"] = float(parameters["scale"]), float(parameters["yaw"])
    parameters["knots"] = parameters["knots"] - start / fps
    inliers = parameters["inlier_frames"] - start
    parameters["inlier_frames"] = inliers[(inliers >= 0) & (inliers < count)]
    phone = read_synchronised(path, ("phone_c2w",), sync, view)["phone_c2w"]
    return ViewFit(phone, details, data["K"], parameters)


def main():
    w, p = snakemake.wildcards, snakemake.params
    sync = read_json(snakemake.input.sync)
    fps = read_json(snakemake.input.views[0])["fps"]
    fits = [_fit(path, sync, view, fps) for path, view in zip(snakemake.input.fits, VIEWS)]
    keypoints = np.stack(
        [Keypoints2D.load(path).synchronised(path, sync, view) for path, view in zip(snakemake.input.keypoints, VIEWS)]
    )
    cameras, report = refine_cameras(fits, fps, p.smoothness, keypoints, p.human_weight, p.min_conf)
    logging.getLogger("capture4d").info("%s/%s cameras refined: %s", w.scene, w.sequence, report)
    for view, c2w, fit, path, meta in zip(VIEWS, cameras, fits, snakemake.output.cameras, snakemake.input.views):
        meta = read_json(meta)
        Cameras(
            frame_ids=np.arange(len(c2w)),
            view_frame_ids=sync["start"][view] + np.arange(len(c2w)),
            c2w=c2w,
            K=fit.K,
            width=meta["width"],
            height=meta["height"],
            registered_frames=np.array(sorted(fit.details)),
        ).save(path)
    write_json(snakemake.output.report, report)


run_stage(snakemake.log[0], main)
