"""Rule triangulate: 3D keypoints per synchronised frame in the scene world."""
import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

import numpy as np

from capture4d.human.triangulate import projection_matrices, refine, triangulate
from capture4d.io import read_json, read_npz, write_npz
from capture4d.logs import run_stage
from capture4d.views import VIEWS, read_synchronised


def main():
    w, p = snakemake.wildcards, snakemake.params
    sync = read_json(snakemake.input.sync)
    keypoints = np.stack([read_synchronised(f, ("keypoints",), sync, view)["keypoints"]
                          for f, view in zip(snakemake.input.keypoints, VIEWS)])
    cameras = [read_npz(f, ("c2w", "K")) for f in snakemake.input.cameras]
    P = np.stack([projection_matrices(c["K"], c["c2w"]) for c in cameras])
    result = triangulate(keypoints, P, p.min_conf, p.min_product, p.gate_px)
    joints = refine(result["start"], result["keypoints"], P,
                    p.bone_weight, p.smooth_weight, p.robust_px, p.iterations)
    confidence = np.where(result["valid"], np.prod(np.where(result["weights"] > 0, result["keypoints"][..., 2], 0), 0), 0)
    logging.getLogger("capture4d").info(
        "%s/%s: %.1f%% of joints triangulated directly, %d view-frames had left/right swapped",
        w.scene, w.sequence, 100 * result["valid"].mean(), int(result["swapped"].sum()))
    write_npz(snakemake.output[0], frame_ids=np.arange(len(joints)), joints=joints, confidence=confidence,
              valid=result["valid"], residual_px=result["residual_px"], swapped=result["swapped"],
              joints_dlt=result["joints"], keypoints2d=result["keypoints"])


run_stage(snakemake.log[0], main)
