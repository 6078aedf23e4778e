"""Rule scene_tsdf: TSDF fusion of the scan's depth into mesh_raw.ply."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

import open3d as o3d

from capture4d.io import atomic_path, read_json
from capture4d.logs import run_stage
from capture4d.scene.frames import scan_from_json
from capture4d.scene.tsdf import fuse


def main():
    p = snakemake.params
    scene = snakemake.wildcards.scene
    indoor, depth_trunc = p.indoor, p.depth_trunc_m
    scan = scan_from_json(read_json(snakemake.input.frames))
    mesh = fuse(scan, scene, p.voxel_m, p.sdf_trunc_m, depth_trunc)
    logging.getLogger("capture4d").info(
        "scene %s (%s, depth truncated at %.1f m): %d vertices, %d triangles",
        scene,
        "indoor" if indoor else "outdoor",
        depth_trunc,
        len(mesh.vertices),
        len(mesh.triangles),
    )
    with atomic_path(snakemake.output[0]) as tmp:
        if not o3d.io.write_triangle_mesh(str(tmp), mesh):
            raise OSError(f"could not write {snakemake.output[0]}")


run_stage(snakemake.log[0], main)
