"""The fit_body stage: the triangulated keypoints of a sequence to an SMPL body in the scene's world
(``Body``), and the fit's losses as a JSON report (read by QC)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..body.lbs import BodyModel
from ..body.model_file import load_body_model
from ..contracts import Body, Cameras, HeightMap, Keypoints3D
from ..geometry import projection_matrices
from ..io import read_json, read_npz, write_json
from .fit import FitWeights, GMMPrior, fit, keypoint_weights
from .stance import StanceSettings, foot_contact


@dataclass(frozen=True)
class FitSettings:
    """config.yaml's ``fit:`` section (and the body model's path)."""

    body_model: str
    device: str  # auto: CUDA where there is one
    dtype: str  # auto: the fit's own (float64)
    iterations_stage_a: int
    iterations_stage_b: int
    tolerance: float
    gmm_prior: str | None  # an .npz of means, covars, weights
    stance: dict  # StanceSettings
    weights: dict  # FitWeights

    def torch_device(self) -> str:
        return ("cuda" if torch.cuda.is_available() else "cpu") if self.device == "auto" else self.device


def _gmm(path: str | None) -> GMMPrior | None:
    if not path:
        return None
    prior = read_npz(path, ("means", "covars", "weights"))
    return GMMPrior(prior["means"], prior["covars"], prior["weights"])


def fit_body(
    keypoints3d: str | Path,
    cameras: list[str],
    heightmap: str | Path,
    sync: str | Path,
    body_out: str | Path,
    report_out: str | Path,
    settings: FitSettings,
    where: str,
) -> None:
    """Fit the sequence and write its ``Body`` (``body_out``) and its losses per stage, final loss
    terms and iterations per stage (``report_out``, JSON); ``where`` names the sequence in the log."""
    log = logging.getLogger("capture4d")
    device = settings.torch_device()
    triangulated = Keypoints3D.load(keypoints3d)
    P = np.stack([projection_matrices(c.K, c.c2w) for c in map(Cameras.load, cameras)])
    grid = HeightMap.load(heightmap).as_dict()
    fps = read_json(sync)["fps"]
    stance = StanceSettings(**settings.stance)
    contact = foot_contact(triangulated.joints, fps, grid, triangulated.valid, stance)
    log.info(
        "%s: foot contact from the 3D keypoints in %s of frames (left heel, left toe, right heel, right toe)",
        where,
        np.round(contact.mean(0), 2).tolist(),
    )
    result = fit(
        BodyModel(load_body_model(settings.body_model), dtype=torch.float64),
        triangulated.joints,
        keypoint_weights(triangulated.valid),
        triangulated.keypoints2d,
        P,
        grid,
        fps,
        FitWeights(**settings.weights),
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
