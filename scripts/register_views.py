"""Rule register_views: frames into the scene's sparse model; the phone trajectory fitted to them,
a camera per raw frame of the view (synchronisation comes after, from these cameras too)."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
from pathlib import Path

import numpy as np
import pycolmap

from capture4d.io import InputError, read_image, read_json, read_npz, write_json, write_npz
from capture4d.logs import Progress, run_stage
from capture4d.views.register import (
    align_trajectory,
    make_extractor,
    person_region,
    register_frame,
    reprojection_px,
    scene_bank,
)


def main():
    w, p = snakemake.wildcards, snakemake.params
    log = logging.getLogger("capture4d")
    view = read_json(snakemake.input.view)
    K = np.asarray(view["K"])
    phone = read_npz(snakemake.input.trajectory, ("c2w",))["c2w"]
    count = len(phone)
    detections = read_npz(snakemake.input.keypoints, ("boxes",))
    boxes, masks = detections["boxes"], detections.get("masks")
    bank = scene_bank(pycolmap.Reconstruction(snakemake.input.model), snakemake.input.database)
    extractor = make_extractor(p.max_features, snakemake.threads)
    sampled = np.unique(np.linspace(0, count - 1, min(p.samples, count)).round().astype(int))
    registered, details = {}, {}
    progress = Progress(f"{w.scene}/{w.sequence} {w.view}: registering", len(sampled), unit="frames")
    for step, i in enumerate(sampled, 1):
        progress(step, registered=len(registered))
        image = read_image(Path(snakemake.input.frames) / f"{i:06d}.jpg", w.scene, w.sequence)
        person = person_region(image.shape[:2], boxes[i], None if masks is None else masks[i])
        result = register_frame(image, person, K, bank, extractor, p.ratio, p.max_error_px, p.min_inliers)
        if result is not None:
            registered[int(i)] = result["c2w"]
            details[int(i)] = result
    ratio = len(registered) / len(sampled)
    log.info("%s/%s %s: %d of %d sampled frames registered", w.scene, w.sequence, w.view, len(registered), len(sampled))
    if ratio < p.min_registered_ratio or len(registered) < 3:
        raise InputError(
            f"{w.scene}/{w.sequence} view {w.view}: only {len(registered)} of {len(sampled)} sampled "
            f"frames registered into the scene's sparse model (need {p.min_registered_ratio:.0%}); "
            "check that the scene scan covers what this phone filmed"
        )
    rng = np.random.default_rng(0)
    c2w, report, parameters = align_trajectory(
        phone,
        registered,
        view["fps"],
        p.ransac_threshold_m,
        p.with_scale,
        p.drift_knot_spacing_s,
        p.drift_smoothness,
        rng,
        p.outlier_m,
        p.outlier_deg,
    )
    reproj_registered = np.concatenate(
        [reprojection_px(d["c2w"], K, d["points2D"], d["points3D"]) for d in details.values()]
    )
    reproj_final = np.concatenate(
        [reprojection_px(c2w[i], K, d["points2D"], d["points3D"]) for i, d in details.items()]
    )
    report.update(
        sampled=len(sampled),
        registered=len(registered),
        registered_ratio=ratio,
        inliers_per_frame_median=float(np.median([d["inliers"] for d in details.values()])),
        reprojection_px_registered_median=float(np.median(reproj_registered)),
        reprojection_px_trajectory_median=float(np.median(reproj_final)),
    )
    log.info("%s/%s %s registration: %s", w.scene, w.sequence, w.view, report)
    frames = sorted(details)
    write_npz(
        snakemake.output.fit,
        frame_ids=np.arange(count),
        phone_c2w=phone,
        c2w=c2w,
        K=K,
        fps=view["fps"],
        registered_frames=np.array(frames),
        point_frame=np.concatenate([np.full(len(details[f]["points2D"]), f) for f in frames]),
        points2D=np.concatenate([details[f]["points2D"] for f in frames]),
        points3D=np.concatenate([details[f]["points3D"] for f in frames]),
        **{f"fit_{k}": v for k, v in parameters.items()},
    )
    write_json(snakemake.output.report, report)


run_stage(snakemake.log[0], main)
