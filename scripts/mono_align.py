"""Rule mono_align: the chunks chained into one frame (eq. 3-4), the metric scale from the bodies'
depths (eq. 6), body and cameras into the scan's world by the view's frames registered there."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
from pathlib import Path

import numpy as np
import torch

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import load_body_model
from capture4d.io import InputError, read_json, read_npz, write_json, write_npz
from capture4d.logs import run_stage
from capture4d.mono import world
from capture4d.mono.align import chain_chunks, to_synchronised
from capture4d.mono.formats import read_human, read_scene_chunk
from capture4d.mono.scale import metric_scale, sample_points


def in_metres(boundaries: list[dict], scale: float) -> list[dict]:
    """The drift at each chunk boundary with its gaps in metres (the chained units over the metric scale)."""
    return [
        {
            **b,
            "centre_gap_median_m": b.pop("centre_gap_median") / scale,
            "centre_gap_max_m": b.pop("centre_gap_max") / scale,
        }
        for b in boundaries
    ]


def main():
    w, p = snakemake.wildcards, snakemake.params
    log = logging.getLogger("capture4d")
    sync, view = read_json(snakemake.input.sync), read_json(snakemake.input.view)
    start, frames = int(sync["start"][w.view]), int(sync["frames"])
    K = np.asarray(view["K"])
    paths = sorted(Path(snakemake.input.chunks).glob("chunk_*.npz"))
    chunks = [to_synchronised(read_scene_chunk(path, w.scene, w.sequence), start, frames) for path in paths]
    chunks = [chunk for chunk in chunks if len(chunk.frame_ids)]  # a chunk outside the synchronised interval
    try:
        transforms, boundaries = chain_chunks(
            chunks, p.threshold, min_confidence=p.min_confidence, min_inliers=p.min_inliers
        )
        scene = world.chained(chunks, transforms, frames)
    except ValueError as err:
        raise InputError(
            f"{snakemake.input.chunks} (scene {w.scene!r}, sequence {w.sequence!r}): {err} (frames "
            f"counted from the synchronised start, the view's frame {start})"
        ) from None
    human = read_human(snakemake.input.human, w.scene, w.sequence)
    model = BodyModel(load_body_model(p.body_model), dtype=torch.float64)
    bodies = world.camera_bodies(model, human)
    points, use = sample_points(
        bodies["vertices"],
        model.faces.numpy(),
        model.foot_vertices.numpy(),
        human["valid"] & scene["has_map"],
        p.scale_points,
    )
    try:
        scale = metric_scale(
            scene["depth"],
            scene["confidence"],
            K,
            (view["width"], view["height"]),
            points,
            use,
            p.min_confidence,
            p.search_px,
            same_row=p.scale_points == "feet",
        )
        log.info("metric scale (eq. 6): %s", scale)
        c2w = world.metric_cameras(scene["c2w"], scale["scale"])
        keys = ("registered_frames", "point_frame", "points2D", "points3D")
        registered = read_npz(snakemake.input.registration, keys)
        anchors = world.anchor_cameras(registered, K, start, frames)
        matrix, registration = world.register_to_scene(c2w, anchors, p.world_threshold_m)
    except ValueError as err:
        raise InputError(f"{w.scene}/{w.sequence} view {w.view}, monocular baseline: {err}") from None
    log.info("into the scan's world: %s", registration)
    body = world.bodies_in_world(model, world.bodies_in_frame(model, bodies, c2w), matrix)
    write_npz(snakemake.output.body, **body, valid=human["valid"], frame_ids=np.arange(frames))
    write_npz(snakemake.output.cameras, c2w=matrix @ c2w, K=K, frame_ids=np.arange(frames))
    report = {
        "view": w.view,
        "frames": frames,
        "chunks": len(chunks),
        "chunk_frames": [len(c.frame_ids) for c in chunks],
        "frames_with_map": int(scene["has_map"].sum()),
        "frames_interpolated": scene["interpolated"],
        "frames_with_person": int(human["valid"].sum()),
        "human_backend": str(read_npz(snakemake.input.human).get("backend", "import")),
        "boundaries": in_metres(boundaries, scale["scale"]),
        "metric_scale": scale,
        "scale_points": p.scale_points,
        "world": registration,
    }
    log.info("%s/%s %s monocular: %s", w.scene, w.sequence, w.view, report)
    write_json(snakemake.output.report, report)


run_stage(snakemake.log[0], main)
