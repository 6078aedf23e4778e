"""Rule scene_tsdf: TSDF fusion of every depth frame at its pose (Open3D) into the raw mesh."""

from __future__ import annotations

import logging
from pathlib import Path

from ...io import read_json
from ...settings import SceneTsdf
from ..frames import scan_from_json
from ..ply import write_mesh
from ..tsdf import fuse

log = logging.getLogger("capture4d")


def scene_tsdf(frames: str | Path, out: str | Path, s: SceneTsdf, indoor: bool, scene: str) -> None:
    """The scan of ``frames`` (frames.json) fused into the raw mesh ``out``, its depth cut where
    the scene's kind (``indoor`` or not) says."""
    depth_trunc_m = s.depth.for_scene(indoor)
    mesh = fuse(scan_from_json(read_json(frames)), scene, s.voxel_m, s.sdf_trunc_m, depth_trunc_m)
    log.info(
        "scene %s (%s, depth truncated at %.1f m): %d vertices, %d triangles",
        scene,
        "indoor" if indoor else "outdoor",
        depth_trunc_m,
        len(mesh.vertices),
        len(mesh.triangles),
    )
    write_mesh(out, mesh)
