"""The mono_evaluate stage: one view's monocular body and cameras against ground truth, with the
two-view branch's metrics (``evaluate``)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from ..contracts import Body
from ..io import read_json, read_npz, write_json
from ..views import read_synchronised
from ..views.frames import sensor_to_upright
from .evaluate import camera_metrics, motion_metrics


@dataclass(frozen=True)
class MonoEvaluationFiles:
    """The monocular body.npz and cameras.npz, view.json and sync.json, the true body.npz and the
    view's true cameras (per raw frame, in the sensor's axes)."""

    body: str | Path
    cameras: str | Path
    view: str | Path
    sync: str | Path
    truth_body: str | Path
    truth_cameras: str | Path


def evaluate_view(files: MonoEvaluationFiles, out: str | Path, where: tuple[str, str, str]) -> None:
    """Write the metrics to ``out`` (JSON); ``where``: (scene, sequence, view)."""
    scene, sequence, view_name = where
    sync, view = read_json(files.sync), read_json(files.view)
    true_body = Body.load(files.truth_body).as_dict()
    body = read_npz(files.body, ("joints", "feet"))
    cameras = read_npz(files.cameras, ("c2w",))["c2w"]
    truth_c2w = read_synchronised(files.truth_cameras, ("c2w",), sync, view_name)["c2w"] @ sensor_to_upright(
        view["rotate_upright_cw"]
    )
    result = {
        "view": view_name,
        **camera_metrics(cameras, truth_c2w),
        **motion_metrics(body["joints"], body["feet"], true_body["joints"], true_body["feet"], sync["fps"]),
    }
    logging.getLogger("capture4d").info("%s/%s %s monocular: %s", scene, sequence, view_name, result)
    write_json(out, result)
