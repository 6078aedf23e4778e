"""Rule keypoints_2d: 23 keypoints (COCO-17 and the feet) and a person box per synchronised frame of one view."""
import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
import zlib
from pathlib import Path

import numpy as np
import torch

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import load_body_model
from capture4d.io import InputError, read_image, read_json, read_npz, write_npz
from capture4d.keypoints.imported import boxes_from_keypoints, read_imported
from capture4d.keypoints.mediapipe_pose import detect
from capture4d.keypoints.simulated import NoiseModel, simulate
from capture4d.logs import run_stage
from capture4d.scene.ply import read_mesh
from capture4d.views.frames import read_meta, sensor_to_upright, upright_points


def main():
    w, p = snakemake.wildcards, snakemake.params
    view = read_json(snakemake.input.view)
    sync = read_json(snakemake.input.sync)
    start, frames = sync["start"][w.view], sync["frames"]
    masks = {}  # only the real detector segments the person; the others give boxes
    if p.backend == "simulated":
        keypoints, boxes, note = simulated(w, p, view, start, frames)
    elif p.backend == "import":
        keypoints, boxes, note = imported(w, view, start, frames)
    else:
        keypoints, boxes, person = detected(w, start + np.arange(frames))
        masks = {"masks": person}
        note = ("MediaPipe BlazePose (solutions.pose, model_complexity 1), 33 landmarks mapped to COCO-17 "
                "and the feet (heel, foot index as the big toe; no small toe)")
    missing = float((keypoints[..., 2] == 0).mean())
    found = float(keypoints[..., 2].any(-1).mean())
    logging.getLogger("capture4d").info("%s/%s %s: %s keypoints for %d frames, person found in %.1f%% of them, "
                                        "%.1f%% of keypoints missing", w.scene, w.sequence, w.view, p.backend, frames,
                                        100 * found, 100 * missing)
    write_npz(snakemake.output[0], frame_ids=np.arange(frames), view_frame_ids=np.arange(frames) + start,
              keypoints=keypoints, boxes=boxes, backend=p.backend, note=note, **masks)


def detected(w, frame_ids):
    """BlazePose on the view's frames ``frame_ids`` (any recorded frames, in order)."""
    folder = Path(snakemake.input.frames)
    keypoints, boxes, masks = detect(read_image(folder / f"{f:06d}.jpg", w.scene, w.sequence) for f in frame_ids)
    if not keypoints[..., 2].any():
        raise InputError(f"{folder} (scene {w.scene!r}, sequence {w.sequence!r}): the detector found no person "
                         f"in any of the {len(frame_ids)} frames of {w.view} it was given")
    return keypoints, boxes, masks


def imported(w, view, start, frames):
    """Keypoints from OpenPose or COCO files, in the recorded frames' pixels, turned upright."""
    view_dir = Path(snakemake.input.recording).parent
    keypoints = read_imported(view_dir, w.scene, w.sequence)
    if len(keypoints) < start + frames:
        raise InputError(f"{view_dir} (scene {w.scene!r}, sequence {w.sequence!r}): the imported keypoints cover "
                         f"{len(keypoints)} frames, the synchronised interval needs {start + frames}")
    keypoints = keypoints[start:start + frames].copy()
    meta = read_meta(view_dir, w.scene, w.sequence)
    keypoints[..., :2] = np.where(keypoints[..., 2:] > 0, upright_points(keypoints[..., :2], meta, view["scale"]), 0)
    boxes = boxes_from_keypoints(keypoints, (view["width"], view["height"]))
    return keypoints, boxes, "imported keypoints (OpenPose or COCO files)"


def simulated(w, p, view, start, frames):
    """The true keypoints projected with noise: synthetic captures only."""
    truth = read_npz(snakemake.input.truth_body, ("global_orient", "body_pose", "betas", "transl"))
    cameras = read_npz(snakemake.input.truth_cameras, ("c2w",))
    # After the performance the performer holds the last pose (as the capture rendered it).
    index = np.minimum(np.arange(frames), len(truth["transl"]) - 1)
    model = BodyModel(load_body_model(p.body_model), dtype=torch.float64)
    with torch.no_grad():
        out = model(*(torch.as_tensor(truth[k][index]) for k in ("global_orient", "body_pose")),
                    torch.as_tensor(truth["betas"]), torch.as_tensor(truth["transl"][index]))
        coco = model.keypoints(out["vertices"], out["joints"]).numpy()
    c2w = cameras["c2w"][start:start + frames] @ sensor_to_upright(view["rotate_upright_cw"])
    scene_v, scene_f = read_mesh(snakemake.input.truth_scene)
    s = p.simulated
    noise = NoiseModel(s["sigma_px"], s["dropout"], s["swap_frames"])
    rng = np.random.default_rng([s["seed"], zlib.crc32(f"{w.scene}/{w.sequence}/{w.view}".encode())])
    keypoints, boxes = simulate(coco, out["vertices"].numpy(), model.data.faces, scene_v, scene_f,
                                np.asarray(view["K"]), c2w, (view["width"], view["height"]), noise, rng)
    return keypoints, boxes, "simulated detector: true keypoints projected with noise (synthetic captures only)"


run_stage(snakemake.log[0], main)
