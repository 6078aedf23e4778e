"""Rule export_scene: The scene for simulators: OBJ + URDF (IsaacGym), convex colliders in an MJCF
(MuJoCo), height map."""

from __future__ import annotations

import logging
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import cast

from ...io import atomic_path, write_json
from ...scene.ply import read_mesh
from ...settings import ExportScene
from ..scene import DECOMPOSITIONS, scene_mjcf, scene_urdf, write_obj

log = logging.getLogger("capture4d")


@dataclass(frozen=True)
class SceneExports:
    """The files export_scene writes."""

    obj: str | Path
    urdf: str | Path
    mjcf: str | Path
    heightmap: str | Path
    report: str | Path


def export_scene(mesh: str | Path, heightmap: str | Path, out: SceneExports, s: ExportScene, scene: str) -> None:
    """The scene for simulators, from its ``mesh`` and ``heightmap``: OBJ and URDF, an MJCF of
    convex colliders (MuJoCo collides each mesh geom as its hull), the height map (``out``)."""
    vertices, faces = read_mesh(mesh)
    write_obj(out.obj, vertices, faces)
    with atomic_path(out.urdf) as tmp:
        tmp.write_text(scene_urdf(Path(out.obj).name, name=scene))
    started = time.perf_counter()
    decompose = cast(Callable[..., list], DECOMPOSITIONS[s.method])  # the methods take different settings
    hulls = decompose(vertices, faces, target_faces=s.target_faces, tile_m=s.tile_m, **s.method_settings())
    seconds = time.perf_counter() - started
    with atomic_path(out.mjcf) as tmp:
        tmp.write_text(scene_mjcf(hulls, name=scene))
    with atomic_path(out.heightmap) as tmp:
        shutil.copyfile(heightmap, tmp)
    report = {
        "triangles": len(faces),
        "hulls": len(hulls),
        "decomposition_s": seconds,
        "hull_vertices": sum(len(v) for v, _ in hulls),
        "method": s.method,
        "parameters": s.method_settings(),
    }
    log.info("scene %s: %s", scene, report)
    write_json(out.report, report)
