"""Rule mono_align: Chunks chained (eq. 3-4), metric scale (eq. 6), body and cameras into the
scan's world."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ...body.lbs import BodyModel
from ...body.model_file import load_body_model
from ...io import InputError, read_json, read_npz, write_json, write_npz
from ...settings import MonoAlign
from .. import world
from ..align import chain_chunks, to_synchronised
from ..formats import read_human, read_scene_chunk
from ..scale import metric_scale, sample_points

log = logging.getLogger("capture4d")


@dataclass(frozen=True)
class MonoView:
    """The view's monocular chunks folder and human, its registration into the scan, view.json, sync.json."""

    chunks: str | Path
    human: str | Path
    registration: str | Path
    view: str | Path
    sync: str | Path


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


def _chained(
    files: MonoView, start: int, frames: int, s: MonoAlign, scene: str, sequence: str
) -> tuple[list, list, dict]:
    """The chunks in the synchronised interval, their boundaries and the chained scene (eq. 3-4)."""
    paths = sorted(Path(files.chunks).glob("chunk_*.npz"))
    chunks = [to_synchronised(read_scene_chunk(path, scene, sequence), start, frames) for path in paths]
    chunks = [chunk for chunk in chunks if len(chunk.frame_ids)]  # a chunk outside the synchronised interval
    try:
        transforms, boundaries = chain_chunks(
            chunks, s.threshold, min_confidence=s.min_confidence, min_inliers=s.min_inliers
        )
        return chunks, boundaries, world.chained(chunks, transforms, frames)
    except ValueError as err:
        raise InputError(
            f"{files.chunks} (scene {scene!r}, sequence {sequence!r}): {err} (frames "
            f"counted from the synchronised start, the view's frame {start})"
        ) from None


def _to_world(
    files: MonoView, model: BodyModel, bodies: dict, human: dict, scene: dict, view: dict, start: int, s: MonoAlign
) -> tuple[dict, np.ndarray, np.ndarray, dict]:
    """The metric scale (eq. 6), the metric cameras, and the similarity into the scan's world."""
    frames = len(scene["has_map"])  # the synchronised frames
    K = np.asarray(view["K"])
    points, use = sample_points(
        bodies["vertices"],
        model.faces.numpy(),
        model.foot_vertices.numpy(),
        human["valid"] & scene["has_map"],
        s.scale.points,
    )
    scale = metric_scale(
        *(scene["depth"], scene["confidence"], K, (view["width"], view["height"]), points, use),
        *(s.min_confidence, s.scale.search_px),
        same_row=s.scale.points == "feet",
    )
    logging.getLogger("capture4d").info("metric scale (eq. 6): %s", scale)
    c2w = world.metric_cameras(scene["c2w"], scale["scale"])
    registered = read_npz(files.registration, ("registered_frames", "point_frame", "points2D", "points3D"))
    anchors = world.anchor_cameras(registered, K, start, frames)
    matrix, registration = world.register_to_scene(c2w, anchors, s.world.threshold_m)
    return scale, c2w, matrix, registration


def mono_align(
    files: MonoView, settings: MonoAlign, outputs: tuple, scene_name: str, sequence: str, view_name: str
) -> None:
    """Write the view's body and cameras in the scan's world and the report (``outputs``: body,
    cameras, report)."""
    where = f"{scene_name}/{sequence}"
    sync, view = read_json(files.sync), read_json(files.view)
    start, frames = int(sync["start"][view_name]), int(sync["frames"])
    chunks, boundaries, scene = _chained(files, start, frames, settings, scene_name, sequence)
    human = read_human(files.human, scene_name, sequence)
    model = BodyModel(load_body_model(settings.body_model.path), dtype=torch.float64)
    bodies = world.camera_bodies(model, human)
    try:
        scale, c2w, matrix, registration = _to_world(files, model, bodies, human, scene, view, start, settings)
    except ValueError as err:
        raise InputError(f"{where} view {view_name}, monocular baseline: {err}") from None
    log.info("into the scan's world: %s", registration)
    body = world.bodies_in_world(model, world.bodies_in_frame(model, bodies, c2w), matrix)
    body_out, cameras_out, report_out = outputs
    write_npz(body_out, **body, valid=human["valid"], frame_ids=np.arange(frames))
    write_npz(cameras_out, c2w=matrix @ c2w, K=np.asarray(view["K"]), frame_ids=np.arange(frames))
    report = {
        "view": view_name,
        "frames": frames,
        "chunks": len(chunks),
        "chunk_frames": [len(c.frame_ids) for c in chunks],
        "frames_with_map": int(scene["has_map"].sum()),
        "frames_interpolated": scene["interpolated"],
        "frames_with_person": int(human["valid"].sum()),
        "human_backend": str(read_npz(files.human).get("backend", "import")),
        "boundaries": in_metres(boundaries, scale["scale"]),
        "metric_scale": scale,
        "scale_points": settings.scale.points,
        "world": registration,
    }
    log.info("%s %s monocular: %s", where, view_name, report)
    write_json(report_out, report)
