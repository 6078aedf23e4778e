"""Monocular-baseline benchmark on a finished demo run with ``mono.enabled``: the side-by-side
table of eval.json, each mono rule's time and memory, and where the monocular error comes from.

  ./run python bench/mono.py [--results results/demo/seq0] [--truth groundtruth/demo/seq0]

Diagnostics against the truth: the metric scale of eq. 6 against the one a similarity of the
chained cameras to the true ones finds (their ratio is eq. 6's error), the single-view fit's
pelvis depth in the camera against the true depth, and the body's size (the fit uses the mean
shape).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from _common import ROOT, checkout_config, print_table, rule_benchmarks
from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.geometry import invert, umeyama
from capture4d.contracts import Body
from capture4d.io import read_json, read_npz
from capture4d.mono import world
from capture4d.mono.align import chain_chunks, to_synchronised
from capture4d.mono.formats import read_human, read_scene_chunk
from capture4d.settings import MonoAlign, from_config
from capture4d.views.frames import sensor_to_upright


def scale_check(results: Path, truth: Path, view: str, sync: dict, report: dict) -> list[tuple]:
    """Eq. 6's scale against the scale that takes the chained cameras onto the true ones."""
    start, frames = int(sync["start"][view]), int(sync["frames"])
    chunks = [
        to_synchronised(read_scene_chunk(p), start, frames)
        for p in sorted((results / "mono" / view / "chunks").glob("chunk_*.npz"))
    ]
    transforms, _ = chain_chunks(chunks, from_config(MonoAlign, checkout_config()).threshold)
    chained = world.chained(chunks, transforms, frames)
    upright = sensor_to_upright(read_json(results / view / "view.json")["rotate_upright_cw"])
    true_c2w = read_npz(truth / f"cameras_{view}.npz")["c2w"][start : start + frames] @ upright
    mapped = chained["has_map"]
    s, _, _ = umeyama(true_c2w[mapped, :3, 3], chained["c2w"][mapped, :3, 3])
    found = report["metric_scale"]["scale"]
    return [
        ("eq. 6 scale (units/m)", found),
        ("true scale of the chain (units/m)", s),
        ("eq. 6 error (%)", 100 * (found / s - 1)),
        ("points sampled", report["metric_scale"]["points"]),
        ("ratios' relative IQR", report["metric_scale"]["relative_iqr"]),
    ]


def depth_check(results: Path, truth: Path, view: str, sync: dict) -> list[tuple]:
    """The single-view fit's pelvis depth in the camera against the true one."""
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    human = read_human(results / "mono" / view / "human.npz")
    pelvis = world.camera_bodies(model, human)["joints"][:, 0]
    start, frames = int(sync["start"][view]), int(sync["frames"])
    upright = sensor_to_upright(read_json(results / view / "view.json")["rotate_upright_cw"])
    true_c2w = read_npz(truth / f"cameras_{view}.npz")["c2w"][start : start + frames] @ upright
    true_body = Body.load(truth / "body.npz").as_dict()
    n = min(frames, len(true_body["joints"]))
    true_cam = np.einsum("tij,tj->ti", invert(true_c2w[:n]), np.c_[true_body["joints"][:n, 0], np.ones(n)])[:, :3]
    ratio = pelvis[:n, 2] / true_cam[:, 2]
    heights = {
        name: float(
            np.ptp(
                model.pose(
                    {
                        "global_orient": np.zeros((1, 3)),
                        "body_pose": np.zeros((1, 23, 3)),
                        "betas": betas,
                        "transl": np.zeros((1, 3)),
                    }
                )["vertices"][0, :, 1]
            )
        )
        for name, betas in (("mean shape", np.zeros(10)), ("performer", true_body["betas"]))
    }
    return [
        ("pelvis depth, fit / truth, median", float(np.median(ratio))),
        ("pelvis depth error, median |%|", float(np.median(np.abs(ratio - 1)) * 100)),
        ("body height, mean shape (m)", heights["mean shape"]),
        ("body height, performer (m)", heights["performer"]),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=ROOT / "results/demo/seq0")
    parser.add_argument("--truth", type=Path, default=ROOT / "groundtruth/demo/seq0")
    args = parser.parse_args()
    evaluation = read_json(args.results / "eval.json")
    if "monocular" not in evaluation:
        raise SystemExit(f"{args.results}/eval.json has no 'monocular' section: run the demo with mono.enabled")
    view = evaluation["monocular"]["view"]
    print_table(
        f"two-view vs monocular ({view})",
        ("metric", "two-view", "monocular", "ratio"),
        [(r["metric"], r["two_view"], r["monocular"], r["ratio"]) for r in evaluation["monocular"]["table"]],
    )
    bench = args.results.parents[1].parent / "benchmarks" / args.results.relative_to(args.results.parents[1]) / "mono"
    rows = [row for row in rule_benchmarks(bench) if row[0].startswith(f"{view}/")]
    print_table(
        "mono rules (benchmark: files)",
        ("rule", "s", "max_rss MiB"),
        rows + [("total", sum(r[1] for r in rows), max(r[2] for r in rows))],
    )
    report = read_json(args.results / "mono" / view / "mono.json")
    print_table(
        "chunk boundaries (drift once chained)",
        ("chunks", "shared frames", "inliers", "link scale", "centre gap m", "rotation gap deg"),
        [
            (
                b["chunks"],
                b["shared_count"],
                b["inlier_ratio"],
                b["link_scale"],
                b["centre_gap_median_m"],
                b["rotation_gap_median_deg"],
            )
            for b in report["boundaries"]
        ],
    )
    sync = read_json(args.results / "sync.json")
    print_table(
        "where the error comes from",
        ("quantity", "value"),
        scale_check(args.results, args.truth, view, sync, report)
        + depth_check(args.results, args.truth, view, sync)
        + [
            ("scale to the scene (world fit)", report["world"]["scale_to_scene"]),
            ("world fit residual, median (m)", report["world"]["residual_median_m"]),
        ],
    )
    print(json.dumps({"frames": report["frames"], "chunks": report["chunks"]}))


if __name__ == "__main__":
    main()
