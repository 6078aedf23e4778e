"""Rule refine_cameras: both phones' cameras in the scene world, refined together."""
import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

import numpy as np

from capture4d.io import read_json, read_npz, write_json, write_npz
from capture4d.logs import run_stage
from capture4d.views import VIEWS
from capture4d.views.register import ViewFit, refine_cameras


def _fit(path) -> ViewFit:
    data = read_npz(path, ("phone_c2w", "K", "point_frame", "points2D", "points3D"))
    details = {int(f): {"points2D": data["points2D"][data["point_frame"] == f],
                        "points3D": data["points3D"][data["point_frame"] == f]}
               for f in np.unique(data["point_frame"])}
    parameters = {k[4:]: data[k] for k in data if k.startswith("fit_")}
    parameters["scale"], parameters["yaw"] = float(parameters["scale"]), float(parameters["yaw"])
    return ViewFit(data["phone_c2w"], details, data["K"], parameters)


def main():
    w, p = snakemake.wildcards, snakemake.params
    fits = [_fit(path) for path in snakemake.input.fits]
    keypoints = np.stack([read_npz(path, ("keypoints",))["keypoints"] for path in snakemake.input.keypoints])
    fps = read_json(snakemake.input.views[0])["fps"]
    cameras, report = refine_cameras(fits, fps, p.smoothness, keypoints, p.human_weight, p.min_conf)
    logging.getLogger("capture4d").info("%s/%s cameras refined: %s", w.scene, w.sequence, report)
    for view, c2w, fit, path, meta in zip(VIEWS, cameras, fits, snakemake.output.cameras, snakemake.input.views):
        meta = read_json(meta)
        write_npz(path, frame_ids=np.arange(len(c2w)), c2w=c2w, K=fit.K, width=meta["width"], height=meta["height"],
                  registered_frames=np.array(sorted(fit.details)))
    write_json(snakemake.output.report, report)


run_stage(snakemake.log[0], main)
