"""Rule mono_human: SMPL per frame in the view's camera with eq. 5's weak-perspective camera
(single-view fit, or imported)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ...body.lbs import BodyModel
from ...body.model_file import load_body_model
from ...contracts import Keypoints2D
from ...io import InputError, read_json
from ...settings import MonoHuman
from ..formats import read_human, write_human
from ..human import fit_single_view

PER_FRAME = ("frame_ids", "global_orient", "body_pose", "cam", "valid")


@dataclass(frozen=True)
class MonoHumanFiles:
    """sync.json and view.json; the fit's keypoints.npz, or the import backend's human.npz."""

    sync: str | Path
    view: str | Path
    keypoints: str | Path | None = None
    imported: str | Path | None = None


def imported_human(path: str | Path, start: int, frames: int, where: tuple[str, str]) -> dict:
    """The imported bodies of the synchronised frames, every one of which the file must hold."""
    scene, sequence = where
    human = read_human(path, scene, sequence)
    index = {int(f): i for i, f in enumerate(human["frame_ids"])}
    wanted = start + np.arange(frames)
    missing = [int(f) for f in wanted if int(f) not in index]
    if missing:
        raise InputError(
            f"{path} (scene {scene!r}, sequence {sequence!r}, field 'frame_ids'): "
            f"{len(missing)} of the synchronised frames {wanted[0]}-{wanted[-1]} missing, "
            f"the first {missing[0]}"
        )
    rows = np.array([index[int(f)] for f in wanted])
    return {k: (v[rows] if k in PER_FRAME or (k == "betas" and v.ndim == 2) else v) for k, v in human.items()}


def _fitted(files: MonoHumanFiles, sync: dict, view_name: str, s: MonoHuman) -> dict:
    """The single-view fit to the view's synchronised 2D keypoints."""
    assert files.keypoints is not None  # the fit's input
    view = read_json(files.view)
    keypoints = Keypoints2D.load(files.keypoints).synchronised(files.keypoints, sync, view_name)
    model = BodyModel(load_body_model(s.body_model.path), dtype=torch.float64)
    first, second = s.iterations
    return fit_single_view(model, keypoints, np.asarray(view["K"]), s.min_conf, (first, second), s.prior)


def mono_human(files: MonoHumanFiles, out: str | Path, s: MonoHuman, where: tuple[str, str, str]) -> None:
    """Write the view's bodies per synchronised frame to ``out`` (human.npz); ``where``: (scene, sequence, view)."""
    scene, sequence, view_name = where
    sync = read_json(files.sync)
    start, frames = int(sync["start"][view_name]), int(sync["frames"])
    if s.backend == "import":
        assert files.imported is not None  # the import backend's input
        human = imported_human(files.imported, start, frames, (scene, sequence))
    else:
        human = _fitted(files, sync, view_name, s)
        human["frame_ids"] = start + np.arange(frames)
    logging.getLogger("capture4d").info(
        "%s/%s %s: %d frames, %d with a person; median weak-perspective scale %.1f px/m",
        scene,
        sequence,
        view_name,
        frames,
        int(human["valid"].sum()),
        float(np.median(human["cam"][:, 0])),
    )
    extra = {k: human[k] for k in ("facing_away", "reprojection_px") if k in human}
    write_human(out, human, backend=np.array(s.backend), **extra)
