"""Rule scene_eval: mesh accuracy against ground truth, and the sparse model's figures."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

import numpy as np

from capture4d.io import read_json, write_json
from capture4d.logs import run_stage
from capture4d.scene.evaluate import mesh_accuracy, sample_surface, visible_from
from capture4d.scene.frames import scan_from_json
from capture4d.scene.ply import read_mesh
from capture4d.sheet import read_markers


def marker_errors(detected_path, truth_path, scene) -> dict:
    """Distance of each detected marker from its true position; true markers not found are listed."""
    truth = {m["id"]: np.array([m["x"], m["y"], m["z"]]) for m in read_markers(truth_path) if m["scene"] == scene}
    found = {m["id"]: np.array([m["x"], m["y"], m["z"]]) for m in read_markers(detected_path) if m["scene"] == scene}
    errors = {str(i): float(np.linalg.norm(found[i] - truth[i])) for i in sorted(truth) if i in found}
    return {
        "marker_error_m": errors,
        "markers_missed": sorted(set(truth) - set(found)),
        "markers_spurious": sorted(set(found) - set(truth)),
    }


def main():
    p = snakemake.params
    scene = snakemake.wildcards.scene
    rng = np.random.default_rng(0)
    scan = scan_from_json(read_json(snakemake.input.frames))
    truth_v, truth_f = read_mesh(snakemake.input.truth)
    truth = sample_surface(truth_v, truth_f, p.samples, rng)
    cameras = [(f.K, f.c2w, f.width, f.height) for f in scan.frames]
    seen = visible_from(truth, truth_v, truth_f, cameras, p.depth_trunc_m)
    result = {"truth_points_seen": int(seen.sum()), "truth_points_sampled": len(truth)}
    for key in ("mesh", "mesh_raw"):
        v, f = read_mesh(snakemake.input[key])
        pred = sample_surface(v, f, p.samples, rng)
        result[key] = mesh_accuracy(pred, (v, f), truth[seen], (truth_v, truth_f))
    result.update(
        chamfer_m=result["mesh"]["chamfer_m"],
        fscore_2cm=result["mesh"]["fscore_2cm"],
        fscore_5cm=result["mesh"]["fscore_5cm"],
    )
    result.update(read_json(snakemake.input.colmap))
    if snakemake.input.get("truth_markers"):
        result.update(marker_errors(snakemake.input.markers, snakemake.input.truth_markers, scene))
    logging.getLogger("capture4d").info("scene %s: %s", scene, result)
    write_json(snakemake.output[0], result)


run_stage(snakemake.log[0], main)
