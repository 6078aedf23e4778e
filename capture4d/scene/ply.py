"""Triangle meshes (PLY): read as numpy arrays, written from Open3D atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import open3d as o3d

from ..io import InputError, atomic_path


def _header_counts(path: Path) -> dict[str, int]:
    """The element counts a PLY header promises ({'vertex': N, 'face': M})."""
    counts: dict[str, int] = {}
    with open(path, "rb") as handle:
        if handle.readline().strip() != b"ply":
            raise InputError(f"{path}: not a PLY file")
        for line in handle:
            words = line.split()
            if words[:1] == [b"end_header"]:
                return counts
            if words[:1] == [b"element"] and len(words) == 3:
                counts[words[1].decode()] = int(words[2])
    raise InputError(f"{path}: not a PLY file (no end of header)")


def read_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles; a truncated file is an error (Open3D returns what it read so far)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    counts = _header_counts(path)
    mesh = o3d.io.read_triangle_mesh(str(path))
    if len(mesh.triangles) == 0:
        raise InputError(f"{path}: unreadable, or a mesh without triangles")
    got = {"vertex": len(mesh.vertices), "face": len(mesh.triangles)}
    if any(counts.get(key, n) > n for key, n in got.items()):
        raise InputError(
            f"{path}: truncated or corrupt (the header promises {counts.get('vertex')} vertices and "
            f"{counts.get('face')} faces, the file holds {got['vertex']} and {got['face']})"
        )
    return np.asarray(mesh.vertices, np.float64), np.asarray(mesh.triangles, np.int64)


def write_mesh(path: str | Path, mesh: o3d.geometry.TriangleMesh) -> None:
    """Write ``mesh`` to ``path`` (the format from its suffix) in place at once; a failed write is an error."""
    with atomic_path(path) as tmp:
        if not o3d.io.write_triangle_mesh(str(tmp), mesh):
            raise OSError(f"could not write {path}")
