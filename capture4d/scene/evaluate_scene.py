"""The scene_eval stage: the scene mesh's accuracy against the true mesh (on the part the scan's
cameras saw), the sparse model's figures, and the detected markers against the true ones."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..io import read_json, write_json
from ..sheet import read_markers
from .evaluate import mesh_accuracy, sample_surface, visible_from
from .frames import scan_from_json
from .ply import read_mesh


def marker_errors(detected_path: str | Path, truth_path: str | Path, scene: str) -> dict:
    """Distance of each detected marker from its true position; true markers not found are listed."""
    truth = {m["id"]: np.array([m["x"], m["y"], m["z"]]) for m in read_markers(truth_path) if m["scene"] == scene}
    found = {m["id"]: np.array([m["x"], m["y"], m["z"]]) for m in read_markers(detected_path) if m["scene"] == scene}
    errors = {str(i): float(np.linalg.norm(found[i] - truth[i])) for i in sorted(truth) if i in found}
    return {
        "marker_error_m": errors,
        "markers_missed": sorted(set(truth) - set(found)),
        "markers_spurious": sorted(set(found) - set(truth)),
    }


def evaluate_scene(
    meshes: tuple[str | Path, str | Path],
    scan_files: tuple[str | Path, str | Path],
    truth_mesh: str | Path,
    markers: tuple[str | Path, str | Path] | None,
    out: str | Path,
    settings: tuple[int, float],
    scene: str,
) -> None:
    """Write the scene's evaluation ``out``; ``meshes``: the mesh and the raw mesh; ``scan_files``:
    frames.json and colmap.json; ``markers``: (detected, true) markers.tsv where the truth has them;
    ``settings``: (surface samples, the depth the cameras see to, m)."""
    samples, depth_trunc_m = settings
    log = logging.getLogger("capture4d")
    rng = np.random.default_rng(0)
    scan = scan_from_json(read_json(scan_files[0]))
    truth_v, truth_f = read_mesh(truth_mesh)
    truth = sample_surface(truth_v, truth_f, samples, rng)
    cameras = [(f.K, f.c2w, f.width, f.height) for f in scan.frames]
    seen = visible_from(truth, truth_v, truth_f, cameras, depth_trunc_m)
    log.info(
        "scene eval: %d of %d true surface points seen by the %d scan frames", seen.sum(), len(truth), len(cameras)
    )
    result: dict = {"truth_points_seen": int(seen.sum()), "truth_points_sampled": len(truth)}
    for key, path in zip(("mesh", "mesh_raw"), meshes):
        v, f = read_mesh(path)
        log.info("scene eval: %s (%d faces): sampling its surface", key, len(f))
        pred = sample_surface(v, f, samples, rng)
        log.info("scene eval: %s: distances of %d points to the true mesh and back", key, len(pred))
        result[key] = mesh_accuracy(pred, (v, f), truth[seen], (truth_v, truth_f))
    result.update(
        chamfer_m=result["mesh"]["chamfer_m"],
        fscore_2cm=result["mesh"]["fscore_2cm"],
        fscore_5cm=result["mesh"]["fscore_5cm"],
    )
    result.update(read_json(scan_files[1]))
    if markers:
        result.update(marker_errors(*markers, scene))
    log.info("scene %s: %s", scene, result)
    write_json(out, result)
