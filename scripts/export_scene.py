"""Rule export_scene: the scene mesh for simulators — OBJ + URDF, MuJoCo colliders, height map."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
import shutil
import time
from pathlib import Path

from capture4d.io import atomic_path, write_json
from capture4d.logs import run_stage
from capture4d.scene.ply import read_mesh
from capture4d.sim.scene import DECOMPOSITIONS, scene_mjcf, scene_urdf, write_obj


def main():
    p, out, scene = snakemake.params, snakemake.output, snakemake.wildcards.scene
    vertices, faces = read_mesh(snakemake.input.mesh)
    write_obj(out.obj, vertices, faces)
    with atomic_path(out.urdf) as tmp:
        tmp.write_text(scene_urdf(Path(out.obj).name, name=scene))
    started = time.perf_counter()
    hulls = DECOMPOSITIONS[p.method](vertices, faces, target_faces=p.target_faces, tile_m=p.tile_m, **p.settings)
    seconds = time.perf_counter() - started
    with atomic_path(out.mjcf) as tmp:
        tmp.write_text(scene_mjcf(hulls, name=scene))
    with atomic_path(out.heightmap) as tmp:
        shutil.copyfile(snakemake.input.heightmap, tmp)
    report = {
        "triangles": len(faces),
        "hulls": len(hulls),
        "decomposition_s": seconds,
        "hull_vertices": sum(len(v) for v, _ in hulls),
        "method": p.method,
        "parameters": p.settings,
    }
    logging.getLogger("capture4d").info("scene %s: %s", scene, report)
    write_json(out.report, report)


run_stage(snakemake.log[0], main)
