"""Rule fit_body: SMPL parameters over the sequence in the scene's world."""

import _checkout  # noqa: F401  (puts this checkout's package on the path, sizes the thread pools)
import logging

import numpy as np
import torch

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import load_body_model
from capture4d.human.fit import FitWeights, GMMPrior, fit, keypoint_weights
from capture4d.geometry import projection_matrices
from capture4d.human.stance import StanceSettings, foot_contact
from capture4d.contracts import Cameras, HeightMap
from capture4d.io import read_json, read_npz, write_npz
from capture4d.logs import run_stage


def main():
    w, p = snakemake.wildcards, snakemake.params
    log = logging.getLogger("capture4d")
    device = ("cuda" if torch.cuda.is_available() else "cpu") if p.device == "auto" else p.device
    triangulated = read_npz(snakemake.input.keypoints3d, ("joints", "valid", "keypoints2d"))
    cameras = [Cameras.load(f).as_dict() for f in snakemake.input.cameras]
    P = np.stack([projection_matrices(c["K"], c["c2w"]) for c in cameras])
    heightmap = HeightMap.load(snakemake.input.heightmap).as_dict()
    fps = read_json(snakemake.input.sync)["fps"]
    gmm = None
    if p.gmm_prior:
        prior = read_npz(p.gmm_prior, ("means", "covars", "weights"))
        gmm = GMMPrior(prior["means"], prior["covars"], prior["weights"])
    contact = foot_contact(triangulated["joints"], fps, heightmap, triangulated["valid"], StanceSettings(**p.stance))
    log.info(
        "%s/%s: foot contact from the 3D keypoints in %s of frames (left heel, left toe, right heel, right toe)",
        w.scene,
        w.sequence,
        np.round(contact.mean(0), 2).tolist(),
    )
    model = BodyModel(load_body_model(p.body_model), dtype=torch.float64)
    result = fit(
        model,
        triangulated["joints"],
        keypoint_weights(triangulated["valid"]),
        triangulated["keypoints2d"],
        P,
        heightmap,
        fps,
        FitWeights(**p.weights),
        gmm,
        (p.iterations_stage_a, p.iterations_stage_b),
        device,
        p.tolerance,
        contact=contact,
        dtype=None if p.dtype == "auto" else getattr(torch, p.dtype),
    )
    log.info(
        "%s/%s: fitted %d frames on %s; iterations per stage %s; final terms %s; loss per stage %s",
        w.scene,
        w.sequence,
        len(result["transl"]),
        device,
        result["iterations"],
        result["terms"],
        result["history"],
    )
    write_npz(
        snakemake.output[0],
        global_orient=result["global_orient"],
        body_pose=result["body_pose"],
        betas=result["betas"],
        transl=result["transl"],
        joints=result["joints"],
        keypoints=result["keypoints"],
        feet=result["feet"],
        contact=result["contact"],
        frame_ids=np.arange(len(result["transl"])),
        loss_terms=np.array(list(result["terms"].items()), dtype=object).astype(str),
        stage_losses=np.array([[k, *v] for k, v in result["history"].items()], dtype=str),
    )


run_stage(snakemake.log[0], main)
