"""Rule export_sim: the sequence for simulators — humanoid MJCF, motion clips, skill plan."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
import pickle

import numpy as np
import torch

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import load_body_model
from capture4d.body.skeleton import JOINT_INDEX
from capture4d.contracts import Body, HeightMap
from capture4d.io import InputError, atomic_path, read_json, write_json, write_npz
from capture4d.logs import run_stage
from capture4d.sim.humanoid import HINGES, humanoid_mjcf
from capture4d.sim.motion import amass_motion, phc_motion, smpl_to_qpos
from capture4d.sim.plan import skill_plan


def main():
    w, p, out = snakemake.wildcards, snakemake.params, snakemake.output
    log = logging.getLogger("capture4d")
    body = Body.load(snakemake.input.body).smpl()
    fps = read_json(snakemake.input.sync)["fps"]
    model = BodyModel(load_body_model(p.body_model), dtype=torch.float64)
    posed = model.pose(body)
    joints, rotations = posed["joints"], posed["joint_rotations"]

    with atomic_path(out.humanoid) as tmp:
        tmp.write_text(
            humanoid_mjcf(
                model, body["betas"], kp=p.humanoid["kp"], kd=p.humanoid["kd"], name=f"{w.scene}_{w.sequence}"
            )
        )
    qpos = smpl_to_qpos(body["global_orient"], body["body_pose"], joints[:, 0])
    write_npz(out.qpos, qpos=qpos, fps=fps, hinges=np.array(HINGES))
    write_npz(out.amass, **amass_motion(body["global_orient"], body["body_pose"], body["transl"], body["betas"], fps))
    clip = phc_motion(body["global_orient"], body["body_pose"], joints[:, 0], body["betas"], rotations, fps)
    with atomic_path(out.phc) as tmp:
        tmp.write_bytes(pickle.dumps({f"{w.scene}_{w.sequence}": clip}))

    skills = p.skills
    heightmap = HeightMap.load(snakemake.input.heightmap).as_dict()
    feet = joints[:, [JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]]]
    try:
        plan = skill_plan(skills, joints[:, 0], feet, heightmap, fps)
    except InputError as err:
        raise InputError(f"{p.sheet} (scene {w.scene!r}, sequence {w.sequence!r}), field 'skills': {err}") from None
    write_json(out.plan, {"scene": w.scene, "sequence": w.sequence, "fps": fps, "frames": len(qpos), "segments": plan})
    log.info(
        "%s/%s: humanoid with %d hinges, %d frames at %g fps, plan %s",
        w.scene,
        w.sequence,
        len(HINGES),
        len(qpos),
        fps,
        [(s["skill"], s["start"], s["end"], s.get("target")) for s in plan],
    )


run_stage(snakemake.log[0], main)
