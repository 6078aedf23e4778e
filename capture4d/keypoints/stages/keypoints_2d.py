"""Rule keypoints_2d: One person per view, COCO-WholeBody's body and feet with confidences, and a
person box per raw frame."""

from __future__ import annotations

import logging
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...contracts import Body, Keypoints2D
from ...io import InputError, read_image, read_json, read_npz
from ...settings import KeypointDetector
from ...views.frames import read_meta, sensor_to_upright, upright_points
from ..imported import boxes_from_keypoints, read_imported
from ..mediapipe_pose import detect

DETECTOR_NOTE = (
    "MediaPipe BlazePose (solutions.pose, model_complexity 1), 33 landmarks mapped to COCO-17 "
    "and the feet (heel, foot index as the big toe; no small toe)"
)


@dataclass(frozen=True)
class KeypointFiles:
    """What a backend reads: view.json always; the frames (detector); the phone folder of the
    imported keypoints and the recording's intrinsics (import); the ground truth (simulated)."""

    view: str | Path
    phone_folder: str | Path
    frames: str | Path | None = None
    recording: str | Path | None = None
    imported: object = None  # the keypoint files (only for Snakemake to re-run on a change)
    truth_body: str | Path | None = None
    truth_cameras: str | Path | None = None
    truth_sync: str | Path | None = None
    truth_scene: str | Path | None = None


def _detected(files: KeypointFiles, frame_ids: np.ndarray, where: tuple[str, str, str]):
    """BlazePose on the view's frames ``frame_ids`` (any recorded frames, in order)."""
    folder = Path(str(files.frames))
    scene, sequence, view = where
    keypoints, boxes, masks = detect(read_image(folder / f"{f:06d}.jpg", scene, sequence) for f in frame_ids)
    if not keypoints[..., 2].any():
        raise InputError(
            f"{folder} (scene {scene!r}, sequence {sequence!r}): the detector found no person "
            f"in any of the {len(frame_ids)} frames of {view} it was given"
        )
    return keypoints, boxes, masks


def _imported(files: KeypointFiles, s: KeypointDetector, view: dict, where: tuple[str, str, str]):
    """Keypoints from OpenPose-style or COCO files, in the recorded frames' pixels, turned upright."""
    view_dir, (scene, sequence, name), frames = Path(files.phone_folder), where, view["frames"]
    keypoints = read_imported(view_dir, scene, sequence, s.import_layout, s.import_person)
    if len(keypoints) < frames:
        raise InputError(
            f"{view_dir} (scene {scene!r}, sequence {sequence!r}): the imported keypoints cover "
            f"{len(keypoints)} frames, {name} has {frames}"
        )
    keypoints = keypoints[:frames].copy()
    meta = read_meta(Path(str(files.recording)).parent, scene, sequence)
    keypoints[..., :2] = np.where(keypoints[..., 2:] > 0, upright_points(keypoints[..., :2], meta, view["scale"]), 0)
    boxes = boxes_from_keypoints(keypoints, (view["width"], view["height"]))
    return keypoints, boxes, f"imported keypoints ({s.import_layout} layout, person {s.import_person})"


def _simulated(files: KeypointFiles, s: KeypointDetector, view: dict, where: tuple[str, str, str]):
    """The true keypoints projected with noise: synthetic captures only."""
    # Imported here: torch and Open3D take seconds to load, which a real detector's run does not need.
    import torch

    from ...body.lbs import BodyModel
    from ...body.model_file import load_body_model
    from ...scene.ply import read_mesh
    from ..simulated import NoiseModel, simulate

    truth = Body.load(str(files.truth_body)).smpl()
    cameras = read_npz(str(files.truth_cameras), ("c2w",))
    start = read_json(str(files.truth_sync))[f"{where[2]}_start"]
    frames = view["frames"]
    # The truth covers the performance: before the sync instant the performer holds the
    # first pose, after its end the last (as the capture rendered it).
    index = np.clip(np.arange(frames) - start, 0, len(truth["transl"]) - 1)
    model = BodyModel(load_body_model(s.body_model.path), dtype=torch.float64)
    with torch.no_grad():
        out = model(
            *(torch.as_tensor(truth[k][index]) for k in ("global_orient", "body_pose")),
            torch.as_tensor(truth["betas"]),
            torch.as_tensor(truth["transl"][index]),
        )
        coco = model.keypoints(out["vertices"], out["joints"]).numpy()
    c2w = cameras["c2w"][:frames] @ sensor_to_upright(view["rotate_upright_cw"])
    scene_v, scene_f = read_mesh(str(files.truth_scene))
    noise = NoiseModel(s.simulated.sigma_px, s.simulated.dropout, s.simulated.swap_frames)
    rng = np.random.default_rng([s.simulated.seed, zlib.crc32("/".join(where).encode())])
    size = (view["width"], view["height"])
    K = np.asarray(view["K"])
    keypoints, boxes = simulate(
        coco, out["vertices"].numpy(), model.data.faces, scene_v, scene_f, K, c2w, size, noise, rng
    )
    return keypoints, boxes, "simulated detector: true keypoints projected with noise (synthetic captures only)"


def keypoints_2d(
    files: KeypointFiles, settings: KeypointDetector, out: str | Path, where: tuple[str, str, str]
) -> None:
    """One person per view, COCO-WholeBody's body and feet with confidences, and a person box per
    raw frame: write the view's keypoints (``out``); ``where``: (scene, sequence, view)."""
    view = read_json(files.view)
    frames = view["frames"]
    masks = None  # only the real detector segments the person; the others give boxes
    if settings.backend == "simulated":
        keypoints, boxes, note = _simulated(files, settings, view, where)
    elif settings.backend == "import":
        keypoints, boxes, note = _imported(files, settings, view, where)
    else:
        keypoints, boxes, masks = _detected(files, np.arange(frames), where)
        note = DETECTOR_NOTE
    missing = float((keypoints[..., 2] == 0).mean())
    found = float(keypoints[..., 2].any(-1).mean())
    logging.getLogger("capture4d").info(
        "%s/%s %s: %s keypoints for %d frames, person found in %.1f%% of them, %.1f%% of keypoints missing",
        *where,
        settings.backend,
        frames,
        100 * found,
        100 * missing,
    )
    Keypoints2D(
        frame_ids=np.arange(frames),
        view_frame_ids=np.arange(frames),
        keypoints=keypoints,
        boxes=boxes,
        backend=np.array(settings.backend),
        note=np.array(note),
        masks=masks,
    ).save(out)
