"""Rule mono_evaluate: The monocular body and cameras against ground truth, beside the two-view
result of the same view."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from ...contracts import Body, Cameras
from ...io import read_json, read_npz, write_json
from ...views import read_synchronised
from ...views.frames import sensor_to_upright
from ..evaluate import side_by_side, view_metrics

log = logging.getLogger("capture4d")


@dataclass(frozen=True)
class MonoEvaluationFiles:
    """The monocular body.npz and cameras.npz, view.json and sync.json, the true body.npz and the
    view's true cameras (per raw frame, in the sensor's axes), and the two-view result beside it."""

    body: str | Path
    cameras: str | Path
    view: str | Path
    sync: str | Path
    truth_body: str | Path
    truth_cameras: str | Path
    two_view_body: str | Path  # the two-view branch's body_aligned.npz and the view's cameras_aligned.npz
    two_view_cameras: str | Path


def mono_evaluate(files: MonoEvaluationFiles, out: str | Path, where: tuple[str, str, str]) -> None:
    """The monocular body and cameras against ground truth with the two-view branch's metrics, and
    the two-view result of the same view beside them (``table``): write them to ``out`` (JSON);
    ``where``: (scene, sequence, view)."""
    scene, sequence, view_name = where
    sync, view = read_json(files.sync), read_json(files.view)
    true_body = Body.load(files.truth_body).as_dict()
    body = read_npz(files.body, ("joints", "feet"))
    cameras = read_npz(files.cameras, ("c2w",))["c2w"]
    truth_c2w = read_synchronised(files.truth_cameras, ("c2w",), sync, view_name)["c2w"] @ sensor_to_upright(
        view["rotate_upright_cw"]
    )
    truth = (truth_c2w, true_body["joints"], true_body["feet"], sync["fps"])
    result = {"view": view_name, **view_metrics(cameras, body["joints"], body["feet"], *truth)}
    two_view = Body.load(files.two_view_body)
    two_view_figures = view_metrics(Cameras.load(files.two_view_cameras).c2w, two_view.joints, two_view.feet, *truth)
    result["table"] = side_by_side(two_view_figures, result)
    log.info("%s/%s %s monocular: %s", scene, sequence, view_name, result)
    write_json(out, result)
