"""Reading triangle meshes (PLY) as numpy arrays."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import open3d as o3d

from ..io import InputError


def read_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    mesh = o3d.io.read_triangle_mesh(str(path))
    if len(mesh.triangles) == 0:
        raise InputError(f"{path}: missing, unreadable, or a mesh without triangles")
    return np.asarray(mesh.vertices, np.float64), np.asarray(mesh.triangles, np.int64)
