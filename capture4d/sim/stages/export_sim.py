"""Rule export_sim: The sequence for simulators: humanoid MJCF, AMASS / PHC / qpos clips, the skill
plan."""

from __future__ import annotations

import logging
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ...body.lbs import BodyModel
from ...body.model_file import load_body_model
from ...body.skeleton import JOINT_INDEX
from ...contracts import Body, HeightMap
from ...io import InputError, atomic_path, read_json, write_json, write_npz
from ...settings import ExportSim, Humanoid
from ..humanoid import HINGES, humanoid_mjcf
from ..motion import amass_motion, phc_motion, smpl_to_qpos
from ..plan import skill_plan

log = logging.getLogger("capture4d")


@dataclass(frozen=True)
class SimExports:
    """The files export_sim writes."""

    humanoid: str | Path
    qpos: str | Path
    amass: str | Path
    phc: str | Path
    plan: str | Path


def _write_motion(model: BodyModel, body: dict, fps: float, out: SimExports, name: str, humanoid: Humanoid) -> dict:
    """Write the humanoid and the motion clips; the posed body (joints, joint_rotations) and qpos."""
    posed = model.pose(body)
    joints, rotations = posed["joints"], posed["joint_rotations"]
    with atomic_path(out.humanoid) as tmp:
        tmp.write_text(humanoid_mjcf(model, body["betas"], kp=humanoid.kp, kd=humanoid.kd, name=name))
    qpos = smpl_to_qpos(body["global_orient"], body["body_pose"], joints[:, 0])
    write_npz(out.qpos, qpos=qpos, fps=fps, hinges=np.array(HINGES))
    write_npz(out.amass, **amass_motion(body["global_orient"], body["body_pose"], body["transl"], body["betas"], fps))
    clip = phc_motion(body["global_orient"], body["body_pose"], joints[:, 0], body["betas"], rotations, fps)
    with atomic_path(out.phc) as tmp:
        tmp.write_bytes(pickle.dumps({name: clip}))
    return posed | {"qpos": qpos}


def export_sim(
    body_path: str | Path,
    sync_path: str | Path,
    heightmap_path: str | Path,
    skills: list,
    out: SimExports,
    settings: ExportSim,
    names: tuple[str, str, str],
) -> None:
    """The sequence for simulators: the humanoid's MJCF, the motion as MuJoCo qpos, AMASS and PHC
    clips, and the skill plan over the scene's height map (``out``); ``skills``: the sheet's
    segments [start, end, skill]; ``names``: (the sheet, scene, sequence)."""
    sheet, scene, sequence = names
    body = Body.load(body_path).smpl()
    fps = read_json(sync_path)["fps"]
    model = BodyModel(load_body_model(settings.body_model.path), dtype=torch.float64)
    posed = _write_motion(model, body, fps, out, f"{scene}_{sequence}", settings.humanoid)
    joints = posed["joints"]
    feet = joints[:, [JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]]]
    heightmap = HeightMap.load(heightmap_path).as_dict()
    try:
        plan = skill_plan(skills, joints[:, 0], feet, heightmap, fps)
    except InputError as err:
        raise InputError(f"{sheet} (scene {scene!r}, sequence {sequence!r}), field 'skills': {err}") from None
    frames = len(posed["qpos"])
    write_json(out.plan, {"scene": scene, "sequence": sequence, "fps": fps, "frames": frames, "segments": plan})
    log.info(
        "%s/%s: humanoid with %d hinges, %d frames at %g fps, plan %s",
        *(scene, sequence, len(HINGES), frames, fps),
        [(s["skill"], s["start"], s["end"], s.get("target")) for s in plan],
    )
