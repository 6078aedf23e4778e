"""Rule replay_sim: the exported clip replayed in MuJoCo, with the policy's rewards and observations."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
import time

import numpy as np

from capture4d.contracts import HeightMap
from capture4d.io import read_json, read_npz, write_json, write_npz
from capture4d.logs import run_stage
from capture4d.sim import imitation
from capture4d.sim.replay import ReplayEnv, foot_sliding_m, segment_rewards


def _stats(values: np.ndarray) -> dict:
    return {"median": float(np.median(values)), "p95": float(np.percentile(values, 95)), "max": float(values.max())}


def main():
    p, w = snakemake.params, snakemake.wildcards
    log = logging.getLogger("capture4d")
    clip = read_npz(snakemake.input.qpos, ("qpos", "fps"))
    qpos, fps = clip["qpos"], float(clip["fps"])
    plan = read_json(snakemake.input.plan)["segments"]
    heightmap = HeightMap.load(snakemake.input.heightmap).as_dict()
    env = ReplayEnv(snakemake.input.humanoid, snakemake.input.scene, p.contact_margin_m)
    started = time.perf_counter()
    reference = env.replay(qpos, fps, p.touch_m)
    seconds = time.perf_counter() - started

    rng = np.random.default_rng(p.seed)
    perturbed_qpos = qpos.copy()
    perturbed_qpos[:, :3] += rng.normal(0, p.perturb_m, (len(qpos), 3))
    perturbed_qpos[:, 7:] += rng.normal(0, p.perturb_rad, (len(qpos), qpos.shape[1] - 7))
    perturbed = env.replay(perturbed_qpos, fps, p.touch_m)
    track_self = imitation.tracking_reward(reference, reference)
    track_perturbed = imitation.tracking_reward(perturbed, reference)
    jitter = imitation.jitter_penalty(qpos[:, 7:])  # the clip's own PD targets as actions

    # The policy's observations on the reference, to check their shapes on real data.
    yaw, _ = imitation.heading_frame(reference["pos"][:, 0], imitation.quat_to_matrix(reference["quat"][:, 0]))
    proprio = imitation.proprioception(reference["pos"], reference["quat"], reference["vel"], reference["angvel"])
    local_map = imitation.egocentric_heightmap(heightmap, reference["pos"][:, 0], yaw)
    targets = imitation.target_states(
        reference["pos"],
        reference["quat"],
        reference["vel"],
        reference["angvel"],
        0,
        reference["pos"][0, 0],
        imitation.quat_to_matrix(reference["quat"][0, 0]),
    )

    skills = segment_rewards(reference, plan, fps)
    report = {
        "frames": len(qpos),
        "fps": fps,
        "replay_fps": len(qpos) / seconds,
        "tracking_self": _stats(track_self) | {"min": float(track_self.min())},
        "tracking_perturbed": _stats(track_perturbed) | {"mean": float(track_perturbed.mean())},
        "perturbation": {"root_m": p.perturb_m, "hinge_rad": p.perturb_rad},
        "clip_jitter_mean": float(jitter.mean()),
        "penetration_m": _stats(reference["penetration_m"]),
        "foot_contact_ratio": reference["foot_contact"].mean(0).tolist(),
        "foot_sliding_mm": 1000 * foot_sliding_m(reference, heightmap),
        "skills": [{k: v for k, v in s.items() if k != "reward"} for s in skills],
        "observation_sizes": {
            "proprioception": proprio.shape[-1],
            "heightmap": list(local_map.shape[-2:]),
            "target_states": list(targets.shape),
        },
    }
    log.info("%s/%s: %s", w.scene, w.sequence, report)
    write_npz(
        snakemake.output.frames,
        tracking_self=track_self,
        tracking_perturbed=track_perturbed,
        penetration_m=reference["penetration_m"],
        foot_contact=reference["foot_contact"],
        **{f"skill_{i}_{s['skill']}": s["reward"] for i, s in enumerate(skills)},
    )
    write_json(snakemake.output.report, report)


run_stage(snakemake.log[0], main)
