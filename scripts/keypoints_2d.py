"""Rule keypoints_2d: keypoints and a person box per raw frame of one view (every frame it recorded)."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
import zlib
from pathlib import Path

import numpy as np
import torch

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import load_body_model
from capture4d.contracts import Body, Keypoints2D
from capture4d.io import InputError, read_image, read_json, read_npz
from capture4d.keypoints.imported import boxes_from_keypoints, read_imported
from capture4d.keypoints.mediapipe_pose import detect
from capture4d.keypoints.simulated import NoiseModel, simulate
from capture4d.logs import run_stage
from capture4d.scene.ply import read_mesh
from capture4d.views.frames import read_meta, sensor_to_upright, upright_points


def main():
    w, p = snakemake.wildcards, snakemake.params
    view = read_json(snakemake.input.view)
    frames = view["frames"]
    masks = {}  # only the real detector segments the person; the others give boxes
    if p.backend == "simulated":
        keypoints, boxes, note = simulated(w, p, view, frames)
    elif p.backend == "import":
        keypoints, boxes, note = imported(w, p, view, frames)
    else:
        keypoints, boxes, person = detected(w, np.arange(frames))
        masks = {"masks": person}
        note = (
            "MediaPipe BlazePose (solutions.pose, model_complexity 1), 33 landmarks mapped to COCO-17 "
            "and the feet (heel, foot index as the big toe; no small toe)"
        )
    missing = float((keypoints[..., 2] == 0).mean())
    found = float(keypoints[..., 2].any(-1).mean())
    logging.getLogger("capture4d").info(
        "%s/%s %s: %s keypoints for %d frames, person found in %.1f%% of them, %.1f%% of keypoints missing",
        w.scene,
        w.sequence,
        w.view,
        p.backend,
        frames,
        100 * found,
        100 * missing,
    )
    Keypoints2D(
        frame_ids=np.arange(frames),
        view_frame_ids=np.arange(frames),
        keypoints=keypoints,
        boxes=boxes,
        backend=np.array(p.backend),
        note=np.array(note),
        **masks,
    ).save(snakemake.output[0])


def detected(w, frame_ids):
    """BlazePose on the view's frames ``frame_ids`` (any recorded frames, in order)."""
    folder = Path(snakemake.input.frames)
    keypoints, boxes, masks = detect(read_image(folder / f"{f:06d}.jpg", w.scene, w.sequence) for f in frame_ids)
    if not keypoints[..., 2].any():
        raise InputError(
            f"{folder} (scene {w.scene!r}, sequence {w.sequence!r}): the detector found no person "
            f"in any of the {len(frame_ids)} frames of {w.view} it was given"
        )
    return keypoints, boxes, masks


def imported(w, p, view, frames):
    """Keypoints from OpenPose-style or COCO files, in the recorded frames' pixels, turned upright."""
    view_dir = Path(p.phone_folder)
    keypoints = read_imported(view_dir, w.scene, w.sequence, p.import_layout, p.import_person)
    if len(keypoints) < frames:
        raise InputError(
            f"{view_dir} (scene {w.scene!r}, sequence {w.sequence!r}): the imported keypoints cover "
            f"{len(keypoints)} frames, {w.view} has {frames}"
        )
    keypoints = keypoints[:frames].copy()
    meta = read_meta(Path(snakemake.input.recording).parent, w.scene, w.sequence)
    keypoints[..., :2] = np.where(keypoints[..., 2:] > 0, upright_points(keypoints[..., :2], meta, view["scale"]), 0)
    boxes = boxes_from_keypoints(keypoints, (view["width"], view["height"]))
    return keypoints, boxes, f"imported keypoints ({p.import_layout} layout, person {p.import_person})"


def simulated(w, p, view, frames):
    """The true keypoints projected with noise: synthetic captures only."""
    truth = Body.load(snakemake.input.truth_body).smpl()
    cameras = read_npz(snakemake.input.truth_cameras, ("c2w",))
    start = read_json(snakemake.input.truth_sync)[f"{w.view}_start"]
    # The truth covers the performance: before the sync instant the performer holds the
    # first pose, after its end the last (as the capture rendered it).
    index = np.clip(np.arange(frames) - start, 0, len(truth["transl"]) - 1)
    model = BodyModel(load_body_model(p.body_model), dtype=torch.float64)
    with torch.no_grad():
        out = model(
            *(torch.as_tensor(truth[k][index]) for k in ("global_orient", "body_pose")),
            torch.as_tensor(truth["betas"]),
            torch.as_tensor(truth["transl"][index]),
        )
        coco = model.keypoints(out["vertices"], out["joints"]).numpy()
    c2w = cameras["c2w"][:frames] @ sensor_to_upright(view["rotate_upright_cw"])
    scene_v, scene_f = read_mesh(snakemake.input.truth_scene)
    s = p.simulated
    noise = NoiseModel(s["sigma_px"], s["dropout"], s["swap_frames"])
    rng = np.random.default_rng([s["seed"], zlib.crc32(f"{w.scene}/{w.sequence}/{w.view}".encode())])
    keypoints, boxes = simulate(
        coco,
        out["vertices"].numpy(),
        model.data.faces,
        scene_v,
        scene_f,
        np.asarray(view["K"]),
        c2w,
        (view["width"], view["height"]),
        noise,
        rng,
    )
    return keypoints, boxes, "simulated detector: true keypoints projected with noise (synthetic captures only)"


run_stage(snakemake.log[0], main)
