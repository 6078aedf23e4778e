"""Rule overlay_video: Both views side by side with the aligned body mesh, its skeleton and the 2D
keypoints drawn in."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from ...body.lbs import BodyModel
from ...body.model_file import load_body_model
from ...contracts import Body, Cameras, Keypoints2D
from ...io import read_image, read_json
from ...logs import Progress
from ...settings import OverlayVideo
from ...views import VIEWS
from ..overlay import draw_overlay, output_size, scale_intrinsics, scale_points, write_overlay_video

log = logging.getLogger("capture4d")


@dataclass(frozen=True)
class _Views:
    """Per view, scaled to the video's height: the frames folder, the size, K, cameras and keypoints."""

    folders: list[str]
    sizes: list[tuple[int, int]]
    new_sizes: list[tuple[int, int]]
    Ks: list[np.ndarray]
    c2w: list[np.ndarray]
    keypoints: list[np.ndarray]


def _views(frames: list[str], cameras: list[str], keypoints: list[str], sync: dict, max_height: int) -> _Views:
    loaded = [Cameras.load(path) for path in cameras]
    height = min(max_height, *(int(c.height) for c in loaded))
    sizes = [(int(c.width), int(c.height)) for c in loaded]
    new_sizes = [output_size(*size, height) for size in sizes]
    return _Views(
        folders=list(frames),
        sizes=sizes,
        new_sizes=new_sizes,
        Ks=[scale_intrinsics(c.K, size, new) for c, size, new in zip(loaded, sizes, new_sizes)],
        c2w=[c.c2w for c in loaded],
        keypoints=[Keypoints2D.load(path).synchronised(path, sync, view) for path, view in zip(keypoints, VIEWS)],
    )


def _frames(model: BodyModel, body: dict, views: _Views, sync: dict, s: OverlayVideo, where: tuple[str, str]):
    """Per drawn frame, the views' images with the body drawn in."""
    faces = model.faces.numpy()
    indices = range(0, sync["frames"], s.step)
    progress = Progress(f"{where[0]}/{where[1]}: overlay", len(indices), unit="frames drawn")
    for done, (i, vertices, joints) in enumerate(_posed(model, body, indices)):
        progress(done)
        images = []
        for v, view in enumerate(VIEWS):
            path = Path(views.folders[v]) / f"{sync['start'][view] + i:06d}.jpg"
            image = cv2.resize(read_image(path, *where), views.new_sizes[v], interpolation=cv2.INTER_AREA)
            points = views.keypoints[v][i].copy()
            points[:, :2] = scale_points(points[:, :2], views.sizes[v], views.new_sizes[v])
            label = f"{view}  frame {i}"
            draw_overlay(image, views.Ks[v], views.c2w[v][i], vertices, faces, joints, points, label, s.mesh_alpha)
            images.append(image)
        yield images


def _posed(model: BodyModel, body: dict, indices: range, chunk: int = 64):
    """Per frame of ``indices``: the frame, the body's vertices and joints, posed ``chunk`` frames
    at a time (one frame at a time the model costs several times more)."""
    for start in range(0, len(indices), chunk):
        frames = np.asarray(indices[start : start + chunk])
        with torch.no_grad():
            out = model(
                *(torch.as_tensor(body[k][frames]) for k in ("global_orient", "body_pose")),
                torch.as_tensor(body["betas"]),
                torch.as_tensor(body["transl"][frames]),
            )
        yield from zip(frames.tolist(), out["vertices"].numpy(), out["joints"].numpy())


def overlay_video(
    body_path: str | Path,
    views: tuple[list[str], list[str], list[str]],
    sync_path: str | Path,
    out: str | Path,
    settings: OverlayVideo,
    where: tuple[str, str],
    threads: int = 1,
) -> None:
    """Both views side by side with the aligned body mesh, its skeleton and the 2D keypoints drawn
    in: write the overlay video ``out``; ``views``: per view the frames folders, aligned cameras and
    2D keypoints; ``where``: (scene, sequence); ``threads`` for PyTorch and OpenCV."""
    torch.set_num_threads(threads)
    cv2.setNumThreads(threads)
    sync = read_json(sync_path)
    body = Body.load(body_path).smpl()
    model = BodyModel(load_body_model(settings.body_model.path), dtype=torch.float64)
    scaled = _views(*views, sync, settings.max_height)
    started = time.perf_counter()
    count = write_overlay_video(
        out,
        _frames(model, body, scaled, sync, settings, where),
        sync["fps"] / settings.step,
        settings.crf,
        settings.preset,
    )
    seconds = time.perf_counter() - started
    log.info(
        "%s/%s: %d frames of %dx%d per view in %.1f s (%.1f frames/s)",
        *where,
        count,
        *scaled.new_sizes[0],
        seconds,
        count / seconds,
    )
