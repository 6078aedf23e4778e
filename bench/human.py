"""Human-branch benchmark: accuracy against the demo's ground truth, noise sweep, time,
memory, and how the per-sequence stages scale with sequence length.

  ./run python bench/human.py [--force] [--sigmas 1 3 6] [--repeats 1 2 4]

1. The demo through the workflow: eval.json's figures, and each human-branch rule's
   wall time and peak memory (benchmark: files).
2. Noise sweep: the simulated detector (keypoints.simulated's settings) at several pixel noise levels, then
   triangulation, the fit and the evaluation, on the demo's registered cameras.
3. Scaling: triangulation and the fit on the sequence repeated 1x, 2x, 4x (played
   forwards, backwards, forwards... so the motion stays continuous), timed in one run.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
import zlib

import numpy as np
import torch

from _common import ROOT, checkout_config, print_table, rule_benchmarks, run_workflow
from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.geometry import projection_matrices
from capture4d.human import evaluate as metrics
from capture4d.human.fit import fit, keypoint_weights
from capture4d.human.triangulate import triangulate_keypoints
from capture4d.keypoints.simulated import NoiseModel, simulate
from capture4d.scene.ply import read_mesh
from capture4d.settings import FitBody, SimulatedDetector, Triangulate, from_config
from capture4d.views import VIEWS, read_synchronised
from capture4d.views.frames import sensor_to_upright

SEQ = ROOT / "results/demo/seq0"
TRUTH = ROOT / "groundtruth/demo/seq0"


def workflow_figures(force: bool) -> None:
    run_workflow(["results/demo/seq0/eval.json"], force)
    result = json.loads((SEQ / "eval.json").read_text())
    keys = (
        "cam_center_err_m",
        "cam_rot_err_deg",
        "kp3d_mpjpe_mm",
        "kp3d_feet_mpjpe_mm",
        "feet_contact_points_mm",
        "mpjpe_mm",
        "w_mpjpe_mm",
        "wa_mpjpe_mm",
        "rte_pct",
        "jitter",
        "jitter_truth",
        "foot_sliding_mm",
        "sync_offset_err_frames",
        "kp2d_detection_rate",
        "kp2d_median_px",
        "kp2d_p90_px",
    )
    backend = result["keypoints_2d"]["v1"]["backend"]
    print_table(
        f"Demo seq0 against ground truth (eval.json, detector: {backend})",
        ("metric", "value"),
        [(k, result[k]) for k in keys],
    )
    for view in VIEWS:
        reg = json.loads((SEQ / view / "registration.json").read_text())
        print_table(
            f"Registration {view}",
            (
                "registered",
                "inliers/frame",
                "residual_before_m",
                "residual_after_m",
                "reproj_px_registered",
                "reproj_px_trajectory",
            ),
            [
                (
                    f"{reg['registered']}/{reg['sampled']}",
                    reg["inliers_per_frame_median"],
                    reg["centre_residual_before_m"]["median"],
                    reg["centre_residual_after_m"]["median"],
                    reg["reprojection_px_registered_median"],
                    reg["reprojection_px_trajectory_median"],
                )
            ],
        )
    refined = json.loads((SEQ / "cameras.json").read_text())
    print_table(
        "Joint camera refinement (both views)",
        ("scene_px_before", "scene_px_after", "human_two_view_px_before", "human_two_view_px_after"),
        [
            (
                refined["scene_reprojection_px_before"],
                refined["scene_reprojection_px_after"],
                refined["human_two_view_px_before"],
                refined["human_two_view_px_after"],
            )
        ],
    )
    rows = [r for r in rule_benchmarks(ROOT / "benchmarks") if r[0].startswith("demo/seq0")]
    rows.append(("total (sequence stages)", sum(r[1] for r in rows), max(r[2] for r in rows)))
    print_table("Per-rule wall time and peak memory (benchmark: files)", ("rule", "wall_s", "max_rss_MiB"), rows)


def _inputs():
    sync = json.loads((SEQ / "sync.json").read_text())
    truth = dict(np.load(TRUTH / "body.npz"))
    cameras = [dict(np.load(SEQ / v / "cameras.npz")) for v in VIEWS]
    views = [json.loads((SEQ / v / "view.json").read_text()) for v in VIEWS]
    truth_cams = [read_synchronised(TRUTH / f"cameras_{v}.npz", ("c2w",), sync, v)["c2w"] for v in VIEWS]
    return sync, truth, cameras, views, truth_cams


def _evaluate(body_joints, feet, keypoints3d, truth, fps):
    n = len(truth["joints"])
    contact = metrics.truth_contact(truth["feet"], fps)
    return {
        "kp3d_mpjpe_mm": metrics.mpjpe(keypoints3d[:n, :17], truth["keypoints"][:, :17]),
        "w_mpjpe_mm": metrics.w_mpjpe(body_joints[:n], truth["joints"]),
        "wa_mpjpe_mm": metrics.wa_mpjpe(body_joints[:n], truth["joints"]),
        "foot_sliding_mm": metrics.foot_sliding_mm(feet[:n], contact),
        "jitter": metrics.jitter_km_s3(body_joints[:n], fps),
    }


def _pipeline(keypoints, P, heightmap, model, fps):
    """Triangulation and the fit with this checkout's settings (config.yaml over the schema's defaults)."""
    config = checkout_config()
    tri, fitting = from_config(Triangulate, config), from_config(FitBody, config)
    timings = {}
    start = time.perf_counter()
    result = triangulate_keypoints(keypoints, P, fps, tri)
    joints = result["joints"]
    timings["triangulate_s"] = time.perf_counter() - start
    start = time.perf_counter()
    body = fit(
        model,
        joints,
        keypoint_weights(result["valid"]),
        result["keypoints"],
        P,
        heightmap,
        fps,
        fitting.weights,
        None,
        (fitting.iterations_stage_a, fitting.iterations_stage_b),
        tolerance=fitting.tolerance,
    )
    timings["fit_s"] = time.perf_counter() - start
    return joints, body, timings


def noise_sweep(sigmas) -> None:
    sync, truth, cameras, views, truth_cams = _inputs()
    fps, frames = sync["fps"], sync["frames"]
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    index = np.minimum(np.arange(frames), len(truth["transl"]) - 1)
    with torch.no_grad():
        out = model(
            *(torch.as_tensor(truth[k][index]) for k in ("global_orient", "body_pose")),
            torch.as_tensor(truth["betas"]),
            torch.as_tensor(truth["transl"][index]),
        )
        coco = model.keypoints(out["vertices"], out["joints"]).numpy()
    scene_v, scene_f = read_mesh(ROOT / "groundtruth/demo/scene_mesh.ply")
    heightmap = dict(np.load(ROOT / "results/demo/scene/heightmap.npz"))
    P = np.stack([projection_matrices(c["K"], c["c2w"]) for c in cameras])
    detector = from_config(SimulatedDetector, checkout_config())
    rows = []
    for sigma in sigmas:
        keypoints = []
        for view, meta, truth_c2w in zip(VIEWS, views, truth_cams):
            c2w = truth_c2w @ sensor_to_upright(meta["rotate_upright_cw"])
            rng = np.random.default_rng([detector.seed, zlib.crc32(f"demo/seq0/{view}".encode())])
            kp, _ = simulate(
                coco,
                out["vertices"].numpy(),
                model.data.faces,
                scene_v,
                scene_f,
                np.asarray(meta["K"]),
                c2w,
                (meta["width"], meta["height"]),
                NoiseModel(sigma, detector.dropout, detector.swap_frames),
                rng,
            )
            keypoints.append(kp)
        joints, body, timings = _pipeline(np.stack(keypoints), P, heightmap, model, fps)
        figures = _evaluate(body["joints"], body["feet"], joints, truth, fps)
        rows.append((sigma, *figures.values(), timings["triangulate_s"], timings["fit_s"]))
    print_table(
        "Noise sweep: simulated detector noise (px) -> accuracy (registered cameras of the demo)",
        (
            "sigma_px",
            "kp3d_mpjpe_mm",
            "w_mpjpe_mm",
            "wa_mpjpe_mm",
            "foot_sliding_mm",
            "jitter",
            "triangulate_s",
            "fit_s",
        ),
        rows,
    )


def _repeat(array: np.ndarray, times: int, axis: int) -> np.ndarray:
    parts = [array if k % 2 == 0 else np.flip(array, axis=axis) for k in range(times)]
    return np.concatenate(parts, axis=axis)


def scaling(repeats) -> None:
    sync, truth, cameras, views, truth_cams = _inputs()
    triangulated = np.load(SEQ / "keypoints3d.npz")
    keypoints = triangulated["keypoints2d"]
    P = np.stack([projection_matrices(c["K"], c["c2w"]) for c in cameras])
    heightmap = dict(np.load(ROOT / "results/demo/scene/heightmap.npz"))
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    rows, base = [], None
    for k in repeats:
        _, _, timings = _pipeline(_repeat(keypoints, k, 1), _repeat(P, k, 1), heightmap, model, sync["fps"])
        total = timings["triangulate_s"] + timings["fit_s"]
        base = base or total
        rows.append((f"{k}x", keypoints.shape[1] * k, timings["triangulate_s"], timings["fit_s"], total, total / base))
    print_table(
        "Scaling of the per-sequence stages with sequence length (one run, same machine)",
        ("length", "frames", "triangulate_s", "fit_s", "total_s", "relative"),
        rows,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--force", action="store_true", help="re-run the demo workflow from scratch")
    parser.add_argument("--sigmas", type=float, nargs="*", default=[1.0, 3.0, 6.0])
    parser.add_argument("--repeats", type=int, nargs="*", default=[1, 2, 4])
    args = parser.parse_args()
    torch.set_num_threads(2)
    workflow_figures(args.force)
    noise_sweep(args.sigmas)
    scaling(args.repeats)
    print(f"\npeak memory of this script: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
