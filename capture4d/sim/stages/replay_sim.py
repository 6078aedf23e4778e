"""Rule replay_sim: MuJoCo replay of the clip in its scene: tracking and skill rewards,
penetration, foot contact."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...contracts import HeightMap
from ...io import read_json, read_npz, write_json, write_npz
from ...settings import ReplaySim
from .. import imitation
from ..replay import ReplayEnv, foot_sliding_m, segment_rewards

log = logging.getLogger("capture4d")


@dataclass(frozen=True)
class ExportedClip:
    """export_sim's files of one sequence, with the scene's height map."""

    qpos: str | Path
    plan: str | Path
    humanoid: str | Path
    scene: str | Path
    heightmap: str | Path


def _stats(values: np.ndarray) -> dict:
    return {"median": float(np.median(values)), "p95": float(np.percentile(values, 95)), "max": float(values.max())}


def _perturbed(qpos: np.ndarray, settings: ReplaySim) -> np.ndarray:
    """The clip with noise on the root's position and on every hinge (the quaternion stays)."""
    rng = np.random.default_rng(settings.seed)
    perturbed = qpos.copy()
    perturbed[:, :3] += rng.normal(0, settings.perturb_m, (len(qpos), 3))
    perturbed[:, 7:] += rng.normal(0, settings.perturb_rad, (len(qpos), qpos.shape[1] - 7))
    return perturbed


def observation_sizes(reference: dict, heightmap: dict) -> dict:
    """The sizes of the policy's observations on the replayed states (to check their shapes on real data)."""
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
    return {
        "proprioception": proprio.shape[-1],
        "heightmap": list(local_map.shape[-2:]),
        "target_states": list(targets.shape),
    }


def replay_sim(
    clip: ExportedClip, settings: ReplaySim, frames_out: str | Path, report_out: str | Path, where: str
) -> None:
    """MuJoCo replay of the clip in its scene, kinematically: tracking and skill rewards,
    penetration, foot contact. Write the per-frame rewards, penetration and contacts (``frames_out``) and
    the report (``report_out``); ``where`` names the sequence in the log."""
    stored = read_npz(clip.qpos, ("qpos", "fps"))
    qpos, fps = stored["qpos"], float(stored["fps"])
    plan = read_json(clip.plan)["segments"]
    heightmap = HeightMap.load(clip.heightmap).as_dict()
    env = ReplayEnv(str(clip.humanoid), str(clip.scene), settings.contact_margin_m)
    started = time.perf_counter()
    reference = env.replay(qpos, fps, settings.touch_m)
    seconds = time.perf_counter() - started
    perturbed = env.replay(_perturbed(qpos, settings), fps, settings.touch_m)
    track_self = imitation.tracking_reward(reference, reference)
    track_perturbed = imitation.tracking_reward(perturbed, reference)
    jitter = imitation.jitter_penalty(qpos[:, 7:])  # the clip's own PD targets as actions
    skills = segment_rewards(reference, plan, fps)
    report = {
        "frames": len(qpos),
        "fps": fps,
        "replay_fps": len(qpos) / seconds,
        "tracking_self": _stats(track_self) | {"min": float(track_self.min())},
        "tracking_perturbed": _stats(track_perturbed) | {"mean": float(track_perturbed.mean())},
        "perturbation": {"root_m": settings.perturb_m, "hinge_rad": settings.perturb_rad},
        "clip_jitter_mean": float(jitter.mean()),
        "penetration_m": _stats(reference["penetration_m"]),
        "foot_contact_ratio": reference["foot_contact"].mean(0).tolist(),
        "foot_sliding_mm": 1000 * foot_sliding_m(reference, heightmap),
        "skills": [{k: v for k, v in s.items() if k != "reward"} for s in skills],
        "observation_sizes": observation_sizes(reference, heightmap),
    }
    log.info("%s: %s", where, report)
    write_npz(
        frames_out,
        tracking_self=track_self,
        tracking_perturbed=track_perturbed,
        penetration_m=reference["penetration_m"],
        foot_contact=reference["foot_contact"],
        **{f"skill_{i}_{s['skill']}": s["reward"] for i, s in enumerate(skills)},
    )
    write_json(report_out, report)
