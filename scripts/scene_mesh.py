"""Rule scene_mesh: cleaned, simplified mesh.ply and the height map."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

import numpy as np
import open3d as o3d

from capture4d.contracts import HeightMap
from capture4d.io import atomic_path, write_json
from capture4d.logs import run_stage
from capture4d.scene.mesh import clean_and_simplify, height_map
from capture4d.scene.ply import read_mesh


def main():
    p = snakemake.params
    vertices, faces = read_mesh(snakemake.input[0])
    vertices, faces, stats = clean_and_simplify(vertices, faces, p.mesh["min_component_m"], p.mesh["target_faces"])
    grid = height_map(vertices, faces, p.heightmap["cell_m"], p.heightmap["max_above_floor_m"])
    stats.update(
        floor_z=float(grid["floor_z"]),
        heightmap_shape=list(grid["height"].shape),
        heightmap_covered=float(np.isfinite(grid["height"]).mean()),
    )
    logging.getLogger("capture4d").info("scene %s: %s", snakemake.wildcards.scene, stats)
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(faces))
    mesh.compute_vertex_normals()
    with atomic_path(snakemake.output.mesh) as tmp:
        if not o3d.io.write_triangle_mesh(str(tmp), mesh):
            raise OSError(f"could not write {snakemake.output.mesh}")
    HeightMap(**grid).save(snakemake.output.heightmap)
    write_json(snakemake.output.stats, stats)


run_stage(snakemake.log[0], main)
