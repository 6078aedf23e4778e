"""Rule fit_body: The staged SMPL fit over the whole sequence, with scene terms from the height
map."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch

from ...body.lbs import BodyModel
from ...body.model_file import load_body_model
from ...body.prior import GMMPrior
from ...contracts import Body, Cameras, HeightMap, Keypoints3D
from ...geometry import projection_matrices
from ...io import read_json, read_npz, write_json
from ...settings import FitBody
from ..fit import fit, keypoint_weights
from ..stance import foot_contact

log = logging.getLogger("capture4d")


def _gmm(path: str | None) -> GMMPrior | None:
    if not path:
        return None
    prior = read_npz(path, ("means", "covars", "weights"))
    return GMMPrior(prior["means"], prior["covars"], prior["weights"])


def fit_report(result: dict, device: str) -> dict:
    """The fit's report: each stage's loss at its start and end, the final stage's loss terms, the
    iterations each stage took, and the device it ran on."""
    return {
        "stages": {
            name: {"start": float(start), "end": float(end)} for name, (start, end) in result["history"].items()
        },
        "terms": {name: float(value) for name, value in result["terms"].items()},
        "iterations": {name: int(n) for name, n in result["iterations"].items()},
        "device": device,
    }


def fit_body(
    keypoints3d: str | Path,
    cameras: list[str],
    heightmap: str | Path,
    sync: str | Path,
    body_out: str | Path,
    report_out: str | Path,
    settings: FitBody,
    where: str,
) -> None:
    """The staged SMPL fit over the whole sequence, with scene terms from the height map: write its
    ``Body`` (``body_out``) and its losses per stage, final loss terms and iterations per stage
    (``report_out``, JSON); ``where`` names the sequence in the log."""
    device = ("cuda" if torch.cuda.is_available() else "cpu") if settings.device == "auto" else settings.device
    triangulated = Keypoints3D.load(keypoints3d)
    P = np.stack([projection_matrices(c.K, c.c2w) for c in map(Cameras.load, cameras)])
    grid = HeightMap.load(heightmap).as_dict()
    fps = read_json(sync)["fps"]
    contact = foot_contact(triangulated.joints, fps, grid, triangulated.valid, settings.stance)
    log.info(
        "%s: foot contact from the 3D keypoints in %s of frames (left heel, left toe, right heel, right toe)",
        where,
        np.round(contact.mean(0), 2).tolist(),
    )
    result = fit(
        BodyModel(load_body_model(settings.body_model.path), dtype=torch.float64),
        triangulated.joints,
        keypoint_weights(triangulated.valid),
        triangulated.keypoints2d,
        P,
        grid,
        fps,
        settings.weights,
        _gmm(settings.gmm_prior),
        (settings.iterations_stage_a, settings.iterations_stage_b),
        device,
        settings.tolerance,
        contact=contact,
        dtype=None if settings.dtype == "auto" else getattr(torch, settings.dtype),
    )
    log.info(
        "%s: fitted %d frames on %s; iterations per stage %s; final terms %s; loss per stage %s",
        where,
        len(result["transl"]),
        device,
        result["iterations"],
        result["terms"],
        result["history"],
    )
    keys = set(Body.KEYS) - {"frame_ids"}
    Body(**{k: result[k] for k in (*keys, "contact")}, frame_ids=np.arange(len(result["transl"]))).save(body_out)
    write_json(report_out, fit_report(result, device))
