"""Rule overlay_video: the aligned body, its skeleton and the 2D keypoints drawn into both views."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
import sys
import time
from pathlib import Path

import cv2
import torch
from tqdm import tqdm

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import load_body_model
from capture4d.contracts import Body, Cameras, Keypoints2D
from capture4d.io import read_image, read_json
from capture4d.logs import run_stage
from capture4d.qc.overlay import draw_overlay, output_size, scale_intrinsics, scale_points, write_overlay_video
from capture4d.views import VIEWS


def main():
    w, p = snakemake.wildcards, snakemake.params
    torch.set_num_threads(snakemake.threads)
    cv2.setNumThreads(snakemake.threads)
    sync = read_json(snakemake.input.sync)
    body = Body.load(snakemake.input.body).smpl()
    model = BodyModel(load_body_model(p.body_model), dtype=torch.float64)
    faces = model.faces.numpy()
    cameras = [Cameras.load(f).as_dict() for f in snakemake.input.cameras]
    keypoints = [Keypoints2D.load(f).synchronised(f, sync, view) for f, view in zip(snakemake.input.keypoints, VIEWS)]
    height = min(p.max_height, *(int(c["height"]) for c in cameras))
    sizes = [(int(c["width"]), int(c["height"])) for c in cameras]
    new_sizes = [output_size(*size, height) for size in sizes]
    Ks = [scale_intrinsics(c["K"], size, new) for c, size, new in zip(cameras, sizes, new_sizes)]
    indices = range(0, sync["frames"], p.step)

    def frames():
        for i in tqdm(indices, desc="overlay", unit="frame", file=sys.stderr, mininterval=10, ascii=True):
            with torch.no_grad():
                out = model(
                    *(torch.as_tensor(body[k][i : i + 1]) for k in ("global_orient", "body_pose")),
                    torch.as_tensor(body["betas"]),
                    torch.as_tensor(body["transl"][i : i + 1]),
                )
            vertices, joints = out["vertices"][0].numpy(), out["joints"][0].numpy()
            views = []
            for v, view in enumerate(VIEWS):
                path = Path(snakemake.input.frames[v]) / f"{sync['start'][view] + i:06d}.jpg"
                image = cv2.resize(read_image(path, w.scene, w.sequence), new_sizes[v], interpolation=cv2.INTER_AREA)
                points = keypoints[v][i].copy()
                points[:, :2] = scale_points(points[:, :2], sizes[v], new_sizes[v])
                draw_overlay(
                    image,
                    Ks[v],
                    cameras[v]["c2w"][i],
                    vertices,
                    faces,
                    joints,
                    points,
                    f"{view}  frame {i}",
                    p.mesh_alpha,
                )
                views.append(image)
            yield views

    started = time.perf_counter()
    count = write_overlay_video(snakemake.output[0], frames(), sync["fps"] / p.step, p.crf)
    seconds = time.perf_counter() - started
    logging.getLogger("capture4d").info(
        "%s/%s: %d frames of %dx%d per view in %.1f s (%.1f frames/s)",
        w.scene,
        w.sequence,
        count,
        *new_sizes[0],
        seconds,
        count / seconds,
    )


run_stage(snakemake.log[0], main)
