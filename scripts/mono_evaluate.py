"""Rule mono_evaluate: the monocular body and cameras against ground truth (the two-view branch's metrics)."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

from capture4d.contracts import Body
from capture4d.io import read_json, read_npz, write_json
from capture4d.logs import run_stage
from capture4d.mono.evaluate import camera_metrics, motion_metrics
from capture4d.views import read_synchronised
from capture4d.views.frames import sensor_to_upright


def main():
    w = snakemake.wildcards
    sync, view = read_json(snakemake.input.sync), read_json(snakemake.input.view)
    truth = Body.load(snakemake.input.truth_body).as_dict()
    body = read_npz(snakemake.input.body, ("joints", "feet"))
    cameras = read_npz(snakemake.input.cameras, ("c2w",))["c2w"]
    truth_c2w = read_synchronised(snakemake.input.truth_cameras, ("c2w",), sync, w.view)["c2w"] @ sensor_to_upright(
        view["rotate_upright_cw"]
    )
    result = {
        "view": w.view,
        **camera_metrics(cameras, truth_c2w),
        **motion_metrics(body["joints"], body["feet"], truth["joints"], truth["feet"], sync["fps"]),
    }
    logging.getLogger("capture4d").info("%s/%s %s monocular: %s", w.scene, w.sequence, w.view, result)
    write_json(snakemake.output[0], result)


run_stage(snakemake.log[0], main)
