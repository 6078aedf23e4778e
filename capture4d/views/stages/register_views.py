"""Rule register_views: Register frames sampled over the whole recording into the scene's sparse
model; fit and drift-correct the phone trajectory (a camera per raw frame: no sync needed)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pycolmap

from ...io import (
    InputError,
    read_json,
    read_npz,
    write_json,
    write_npz,
)
from ...settings import RegisterViews
from ..absolute_pose import register_sampled, registration_figures, scene_bank
from ..drift import align_trajectory

log = logging.getLogger("capture4d")


def register_views(
    scene_files: tuple[Path, Path],
    view_files: dict[str, Path],
    outputs: tuple[str | Path, str | Path],
    settings: RegisterViews,
    threads: int,
    where: tuple[str, str, str],
) -> None:
    """A view into the scene: frames sampled over the whole recording registered into the scene's
    sparse model, the phone trajectory fitted to them and drift-corrected: a camera per raw frame
    (no sync needed). ``outputs``: registration.npz and its report (registration.json).

    ``scene_files`` are the sparse model's folder and its feature database; ``view_files`` the
    view's ``frames`` folder, ``view`` (view.json), ``trajectory`` and ``keypoints`` (npz);
    ``where`` is (scene, sequence, view), named in messages.
    """
    scene, sequence, name = where
    view = read_json(view_files["view"])
    K = np.asarray(view["K"])
    phone = read_npz(view_files["trajectory"], ("c2w",))["c2w"]
    bank = scene_bank(pycolmap.Reconstruction(str(scene_files[0])), scene_files[1])
    sampled = np.unique(np.linspace(0, len(phone) - 1, min(settings.samples, len(phone))).round().astype(int))
    details = register_sampled(view_files, sampled, K, bank, settings, threads, where)
    log.info("%s/%s %s: %d of %d sampled frames registered", scene, sequence, name, len(details), len(sampled))
    if len(details) / len(sampled) < settings.min_registered_ratio or len(details) < 3:
        raise InputError(
            f"{scene}/{sequence} view {name}: only {len(details)} of {len(sampled)} sampled "
            f"frames registered into the scene's sparse model (need {settings.min_registered_ratio:.0%}); "
            "check that the scene scan covers what this phone filmed"
        )
    c2w, report, parameters = align_trajectory(
        phone,
        {i: d["c2w"] for i, d in details.items()},
        view["fps"],
        settings.ransac_threshold_m,
        settings.with_scale,
        settings.drift_knot_spacing_s,
        settings.drift_smoothness,
        np.random.default_rng(0),
        settings.outlier_m,
        settings.outlier_deg,
    )
    report.update(registration_figures(details, c2w, K, len(sampled)))
    log.info("%s/%s %s registration: %s", scene, sequence, name, report)
    frames = sorted(details)
    fit = {
        "frame_ids": np.arange(len(phone)),
        "phone_c2w": phone,
        "c2w": c2w,
        "K": K,
        "fps": view["fps"],
        "registered_frames": np.array(frames),
        "point_frame": np.concatenate([np.full(len(details[f]["points2D"]), f) for f in frames]),
        "points2D": np.concatenate([details[f]["points2D"] for f in frames]),
        "points3D": np.concatenate([details[f]["points3D"] for f in frames]),
        **{f"fit_{k}": v for k, v in parameters.items()},
    }
    write_npz(outputs[0], **fit)
    write_json(outputs[1], report)
