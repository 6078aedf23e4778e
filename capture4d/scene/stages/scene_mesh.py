"""Rule scene_mesh: Clean-up and quadric decimation (pymeshlab); the height map for contact and
simulators."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import open3d as o3d

from ...contracts import HeightMap
from ...io import write_json
from ...settings import SceneMesh
from ..mesh import clean_and_simplify, height_map
from ..ply import read_mesh, write_mesh

log = logging.getLogger("capture4d")


def scene_mesh(
    mesh_raw: str | Path, outputs: tuple[str | Path, str | Path, str | Path], s: SceneMesh, scene: str
) -> None:
    """The raw mesh cleaned and simplified, and its height map; ``outputs``: mesh.ply,
    heightmap.npz and their figures (mesh.json)."""
    mesh_out, heightmap_out, stats_out = outputs
    log.info("scene mesh: reading %s", mesh_raw)
    vertices, faces = read_mesh(mesh_raw)
    vertices, faces, stats = clean_and_simplify(vertices, faces, s.mesh.min_component_m, s.mesh.target_faces)
    grid = height_map(vertices, faces, s.heightmap.cell_m, s.heightmap.max_above_floor_m)
    stats.update(
        floor_z=float(grid["floor_z"]),
        heightmap_shape=list(grid["height"].shape),
        heightmap_covered=float(np.isfinite(grid["height"]).mean()),
    )
    log.info("scene %s: %s", scene, stats)
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(faces))
    mesh.compute_vertex_normals()
    write_mesh(mesh_out, mesh)
    HeightMap(**grid).save(heightmap_out)
    write_json(stats_out, stats)
