"""Rule view_trajectory: one upright-camera pose per frame in the phone's own world."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

from capture4d.io import describe, read_json, write_json, write_npz
from capture4d.logs import run_stage
from capture4d.views.frames import sensor_to_upright
from capture4d.views.trajectory import check_coverage, fill, read_samples


def main():
    w, p = snakemake.wildcards, snakemake.params
    view = read_json(snakemake.input.view)
    frames, poses = read_samples(snakemake.input.trajectory, w.scene, w.sequence)
    check_coverage(
        frames,
        view["frames"],
        p.min_trajectory_coverage,
        p.max_trajectory_gap_frames,
        describe(snakemake.input.trajectory, w.scene, w.sequence),
    )
    filled, report = fill(frames, poses, view["frames"])
    filled = filled @ sensor_to_upright(view["rotate_upright_cw"])
    logging.getLogger("capture4d").info("%s/%s %s trajectory: %s", w.scene, w.sequence, w.view, report)
    write_npz(
        snakemake.output.poses,
        frame_ids=range(view["frames"]),
        c2w=filled,
        sampled=[f in set(frames.tolist()) for f in range(view["frames"])],
    )
    write_json(snakemake.output.report, report)


run_stage(snakemake.log[0], main)
