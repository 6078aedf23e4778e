"""Rule scene_eval: Mesh accuracy against the ground-truth room, and the sparse model's figures."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ...io import read_json, write_json
from ...settings import SceneEval
from ..evaluate import marker_errors, mesh_accuracy, sample_surface, visible_from
from ..frames import scan_from_json
from ..ply import read_mesh

log = logging.getLogger("capture4d")


def scene_eval(
    meshes: tuple[str | Path, str | Path],
    scan_files: tuple[str | Path, str | Path],
    truth_mesh: str | Path,
    marker_files: tuple[str | Path, str | Path] | None,
    out: str | Path,
    s: SceneEval,
    indoor: bool,
    scene: str,
) -> None:
    """Write the scene's evaluation ``out``; ``meshes``: the mesh and the raw mesh; ``scan_files``:
    frames.json and colmap.json; ``marker_files``: (detected, true) markers.tsv where the truth has them.
    The truth is what the scan's cameras saw, to the depth the scene's kind (``indoor``) fused."""
    rng = np.random.default_rng(0)
    scan = scan_from_json(read_json(scan_files[0]))
    truth_v, truth_f = read_mesh(truth_mesh)
    truth = sample_surface(truth_v, truth_f, s.samples, rng)
    cameras = [(f.K, f.c2w, f.width, f.height) for f in scan.frames]
    seen = visible_from(truth, truth_v, truth_f, cameras, s.depth.for_scene(indoor))
    log.info(
        "scene eval: %d of %d true surface points seen by the %d scan frames", seen.sum(), len(truth), len(cameras)
    )
    result: dict = {"truth_points_seen": int(seen.sum()), "truth_points_sampled": len(truth)}
    for key, path in zip(("mesh", "mesh_raw"), meshes):
        v, f = read_mesh(path)
        log.info("scene eval: %s (%d faces): sampling its surface", key, len(f))
        pred = sample_surface(v, f, s.samples, rng)
        log.info("scene eval: %s: distances of %d points to the true mesh and back", key, len(pred))
        result[key] = mesh_accuracy(pred, (v, f), truth[seen], (truth_v, truth_f))
    result.update(
        chamfer_m=result["mesh"]["chamfer_m"],
        fscore_2cm=result["mesh"]["fscore_2cm"],
        fscore_5cm=result["mesh"]["fscore_5cm"],
    )
    result.update(read_json(scan_files[1]))
    if marker_files:
        result.update(marker_errors(*marker_files, scene))
    log.info("scene %s: %s", scene, result)
    write_json(out, result)
