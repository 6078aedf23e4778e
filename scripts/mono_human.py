"""Rule mono_human: SMPL per synchronised frame in one view's camera with eq. 5's weak-perspective
camera: a single-view fit to the view's 2D keypoints (built in), or a VIMO/GVHMR/4D-Humans-style
file checked and cut to the synchronised frames (import)."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

import numpy as np
import torch

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import load_body_model
from capture4d.contracts import Keypoints2D
from capture4d.io import InputError, read_json
from capture4d.logs import run_stage
from capture4d.mono.formats import read_human, write_human
from capture4d.mono.human import fit_single_view


def imported(start: int, frames: int) -> dict:
    """The imported bodies of the synchronised frames, every one of which the file must hold."""
    w = snakemake.wildcards
    human = read_human(snakemake.input.imported, w.scene, w.sequence)
    index = {int(f): i for i, f in enumerate(human["frame_ids"])}
    wanted = start + np.arange(frames)
    missing = [int(f) for f in wanted if int(f) not in index]
    if missing:
        raise InputError(
            f"{snakemake.input.imported} (scene {w.scene!r}, sequence {w.sequence!r}, field 'frame_ids'): "
            f"{len(missing)} of the synchronised frames {wanted[0]}-{wanted[-1]} missing, "
            f"the first {missing[0]}"
        )
    rows = np.array([index[int(f)] for f in wanted])
    per_frame = ("frame_ids", "global_orient", "body_pose", "cam", "valid")
    return {k: (v[rows] if k in per_frame or (k == "betas" and v.ndim == 2) else v) for k, v in human.items()}


def main():
    w, p = snakemake.wildcards, snakemake.params
    sync = read_json(snakemake.input.sync)
    start, frames = int(sync["start"][w.view]), int(sync["frames"])
    if p.backend == "import":
        human = imported(start, frames)
    else:
        view = read_json(snakemake.input.view)
        keypoints = Keypoints2D.load(snakemake.input.keypoints).synchronised(snakemake.input.keypoints, sync, w.view)
        model = BodyModel(load_body_model(p.body_model), dtype=torch.float64)
        human = fit_single_view(model, keypoints, np.asarray(view["K"]), p.min_conf, tuple(p.iterations), p.prior)
        human["frame_ids"] = start + np.arange(frames)
    logging.getLogger("capture4d").info(
        "%s/%s %s: %d frames, %d with a person; median weak-perspective scale %.1f px/m",
        w.scene,
        w.sequence,
        w.view,
        frames,
        int(human["valid"].sum()),
        float(np.median(human["cam"][:, 0])),
    )
    extra = {k: human[k] for k in ("facing_away", "reprojection_px") if k in human}
    write_human(snakemake.output[0], human, backend=np.array(p.backend), **extra)


run_stage(snakemake.log[0], main)
