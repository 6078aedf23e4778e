"""Rule triangulate: 3D keypoints per synchronised frame in the scene world."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

import numpy as np

from capture4d.contracts import Cameras, Keypoints2D, Keypoints3D
from capture4d.geometry import projection_matrices
from capture4d.human.triangulate import KEPT, Settings, triangulate
from capture4d.io import read_json
from capture4d.logs import run_stage
from capture4d.views import VIEWS


def main():
    w = snakemake.wildcards
    sync = read_json(snakemake.input.sync)
    keypoints = np.stack(
        [Keypoints2D.load(f).synchronised(f, sync, view) for f, view in zip(snakemake.input.keypoints, VIEWS)]
    )
    cameras = [Cameras.load(f).as_dict() for f in snakemake.input.cameras]
    P = np.stack([projection_matrices(c["K"], c["c2w"]) for c in cameras])
    result = triangulate(keypoints, P, sync["fps"], Settings.from_config(dict(snakemake.params.items())))
    counts = dict(zip(result["status_names"].tolist(), result["status_counts"].tolist()))
    kept = {k: v for k, v in counts.items() if k in KEPT}
    dropped = {k: v for k, v in counts.items() if k not in KEPT}
    logging.getLogger("capture4d").info(
        "%s/%s: %d of %d joint-frames kept %s, dropped %s; %d view-frames had left/right swapped; "
        "refinement %s after %d iterations; views' median residual %s px",
        w.scene,
        w.sequence,
        sum(kept.values()),
        sum(counts.values()),
        kept,
        dropped,
        int(result["swapped"].sum()),
        "converged" if result["converged"] else "stopped",
        result["iterations"],
        np.round(result["view_offset_px"], 1).tolist(),
    )
    stored = set(Keypoints3D.KEYS) - {"frame_ids", "keypoints2d"}
    Keypoints3D(
        frame_ids=np.arange(len(result["joints"])),
        keypoints2d=result["keypoints"],
        **{key: result[key] for key in stored},
    ).save(snakemake.output[0])


run_stage(snakemake.log[0], main)
