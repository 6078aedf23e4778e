"""Contact alignment and simulator export benchmark on the demo.

  ./run python bench/export.py [--force] [--yaw-deg 2] [--offset 0.15 -0.10 0.03]

1. Contact alignment: the demo's fitted body and cameras moved together by a known world
   transform (as a registration error would place them), then aligned onto the scan's
   markers by the closed form and by gradient descent: foot-marker error before and
   after, how well the known transform is undone, the projection change, the time.
2. Export and replay through the workflow (export_scene, export_sim, replay_sim):
   collider figures, MJCF load time, replay speed, penetration, foot contact and
   sliding, tracking and skill rewards, and each rule's time and memory. The true motion
   (ground truth, its own humanoid) replayed in the same colliders and scored on the same
   plan is the reference: what the proxies and colliders cost, without the fit's error.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
import torch

from _common import ROOT, checkout_config, print_table, rule_benchmarks, run_workflow
from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.contracts import Body
from capture4d.geometry import project, rotation_angle_deg
from capture4d.human import contact
from capture4d.settings import AlignContact, Humanoid, ReplaySim, from_config
from capture4d.sheet import marker_positions, read_sequences, rows_by_sequence, sequence_row
from capture4d.sim.humanoid import humanoid_mjcf
from capture4d.sim.motion import smpl_to_qpos
from capture4d.sim.replay import ReplayEnv, segment_rewards
from capture4d.views import VIEWS

HUMANOID, REPLAY = from_config(Humanoid, checkout_config()), from_config(ReplaySim, checkout_config())

SEQ = ROOT / "results/demo/seq0"
SIM = SEQ / "sim"


def alignment_figures(yaw_deg: float, offset: np.ndarray) -> None:
    settings = from_config(AlignContact, checkout_config())
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    body = Body.load(SEQ / "body_aligned.npz").as_dict()
    cameras = [dict(np.load(SEQ / view / "cameras_aligned.npz")) for view in VIEWS]
    pelvis_rest = model.rest_joints(torch.as_tensor(body["betas"]))[0].numpy()
    error = contact.yaw_transform(np.radians(yaw_deg), offset)
    shifted = contact.move_body(error, body, pelvis_rest)
    shifted_c2w = [contact.transform_cameras(error, cam["c2w"]) for cam in cameras]

    markers = marker_positions(ROOT / "results/demo/scene/markers.tsv", "demo")
    sheet = ROOT / "data/sequences.tsv"
    annotated = sequence_row(rows_by_sequence(read_sequences(sheet)), sheet, "demo", "seq0")["contacts"]
    contacts = contact.resolve_contacts(annotated, markers, len(body["transl"]), "demo/seq0")
    shifted_joints = model.pose(shifted)["joints"]
    rows = []
    for method in ("closed_form", "gradient_descent"):
        started = time.perf_counter()
        M, decision = contact.decide_alignment(
            shifted["feet"], contacts, method, settings.tolerance_m, settings.gate_m, None, settings.scan_gate_px
        )
        seconds = time.perf_counter() - started
        undone = M @ error
        moved = contact.move_body(M, shifted, pelvis_rest)
        moved_joints = model.pose(moved)["joints"]
        change = max(
            np.abs(
                project(moved_joints[i], cam["K"], M @ c2w[i])[0] - project(shifted_joints[i], cam["K"], c2w[i])[0]
            ).max()
            for cam, c2w in zip(cameras, shifted_c2w)
            for i in range(len(moved_joints))
        )
        rows.append(
            (
                method,
                decision["status"],
                100 * decision["residual_before_m"],
                100 * decision["residual_after_m"],
                float(rotation_angle_deg(undone[:3, :3], np.eye(3))),
                1000 * np.linalg.norm(undone[:3, 3]),
                change,
                1000 * seconds,
            )
        )
    print(f"\nknown error: yaw {yaw_deg} deg, offset {offset.tolist()} m; contacts {annotated}")
    print_table(
        "Contact alignment of the shifted demo",
        ("method", "status", "before_cm", "after_cm", "left_yaw_deg", "left_offset_mm", "proj_change_px", "ms"),
        rows,
    )


def export_figures(force: bool) -> None:
    targets = ["results/demo/seq0/sim/replay.json"]
    run_workflow(
        targets, force=False, extra=["--forcerun", "export_scene", "export_sim", "replay_sim"] if force else []
    )
    colliders = json.loads((ROOT / "results/demo/sim/colliders.json").read_text())
    replay = json.loads((SIM / "replay.json").read_text())
    started = time.perf_counter()
    mujoco.MjModel.from_xml_path(str(SIM / "humanoid.xml"))
    humanoid_s = time.perf_counter() - started
    started = time.perf_counter()
    env = ReplayEnv(SIM / "humanoid.xml", ROOT / "results/demo/sim/scene.xml", REPLAY.contact_margin_m)
    world_s = time.perf_counter() - started
    print_table(
        "Colliders and loading",
        ("triangles", "hulls", "decomposition_s", "humanoid_load_ms", "world_load_ms", "geoms"),
        [
            (
                colliders["triangles"],
                colliders["hulls"],
                colliders["decomposition_s"],
                1000 * humanoid_s,
                1000 * world_s,
                env.model.ngeom,
            )
        ],
    )
    pen = replay["penetration_m"]
    print_table(
        "Replay",
        (
            "frames",
            "replay_fps",
            "pen_median_cm",
            "pen_p95_cm",
            "pen_max_cm",
            "foot_contact_L_R",
            "sliding_mm",
            "track_self_min",
            "track_perturbed_mean",
        ),
        [
            (
                replay["frames"],
                replay["replay_fps"],
                100 * pen["median"],
                100 * pen["p95"],
                100 * pen["max"],
                "/".join(f"{r:.2f}" for r in replay["foot_contact_ratio"]),
                replay["foot_sliding_mm"],
                replay["tracking_self"]["min"],
                replay["tracking_perturbed"]["mean"],
            )
        ],
    )
    truth_pen, truth_skills = truth_replay(replay["fps"])
    print_table(
        "Penetration (cm): the fit against the true motion, same colliders",
        ("motion", "median", "p95", "max"),
        [
            ("fitted", 100 * pen["median"], 100 * pen["p95"], 100 * pen["max"]),
            ("truth", *(100 * np.percentile(truth_pen, [50, 95])), 100 * truth_pen.max()),
        ],
    )
    print_table(
        "Skill rewards of the clip's own segments",
        ("skill", "start", "end", "mean", "max", "truth_mean"),
        [
            (s["skill"], s["start"], s["end"], s["mean"], s["max"], t["mean"])
            for s, t in zip(replay["skills"], truth_skills)
        ],
    )
    rows = [
        r
        for r in rule_benchmarks(ROOT / "benchmarks/demo")
        if r[0].split("/")[-1] in ("export_scene", "export_sim", "replay_sim", "align_contact", "scene_markers")
    ]
    print_table("Rules (wall s, peak RSS MiB)", ("rule", "s", "max_rss_mib"), rows)


def truth_replay(fps: float) -> tuple[np.ndarray, list[dict]]:
    """The true motion replayed in the exported colliders: penetration per frame, and the
    plan's skill rewards."""
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    truth = Body.load(ROOT / "groundtruth/demo/seq0/body.npz").as_dict()
    plan = json.loads((SIM / "plan.json").read_text())["segments"]
    with tempfile.TemporaryDirectory() as folder:
        humanoid = Path(folder) / "humanoid.xml"
        humanoid.write_text(humanoid_mjcf(model, truth["betas"], HUMANOID.kp, HUMANOID.kd))
        env = ReplayEnv(humanoid, ROOT / "results/demo/sim/scene.xml", REPLAY.contact_margin_m)
    qpos = smpl_to_qpos(truth["global_orient"], truth["body_pose"], truth["joints"][:, 0])
    states = env.replay(qpos, fps, REPLAY.touch_m)
    within = [s for s in plan if s["end"] < len(truth["joints"])]
    return states["penetration_m"], segment_rewards(states, within, fps)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--force", action="store_true", help="re-run the export rules first")
    parser.add_argument("--yaw-deg", type=float, default=2.0)
    parser.add_argument("--offset", type=float, nargs=3, default=(0.15, -0.10, 0.03))
    args = parser.parse_args()
    export_figures(args.force)
    alignment_figures(args.yaw_deg, np.array(args.offset))


if __name__ == "__main__":
    main()
