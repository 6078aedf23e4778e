"""Mesh clean-up and simplification with pymeshlab, and the scene's height map."""

from __future__ import annotations

import logging

import numpy as np
import open3d as o3d
import pymeshlab

from ..logs import heartbeat

log = logging.getLogger("capture4d")


def clean_and_simplify(
    vertices: np.ndarray, faces: np.ndarray, min_component_m: float, target_faces: int
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Remove duplicates, small components and non-manifold parts, then quadric decimation."""
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(vertices, np.float64), face_matrix=np.asarray(faces, np.int32)))
    before = ms.current_mesh().face_number()
    log.info("scene mesh: cleaning %d faces (duplicates, small pieces, non-manifold parts)", before)
    with heartbeat("scene mesh: cleaning"):
        ms.meshing_remove_duplicate_vertices()
        ms.meshing_remove_duplicate_faces()
        ms.meshing_remove_null_faces()
        ms.meshing_remove_connected_component_by_diameter(mincomponentdiag=pymeshlab.PureValue(min_component_m))
        ms.meshing_repair_non_manifold_edges()
        ms.meshing_repair_non_manifold_vertices()
        ms.meshing_remove_unreferenced_vertices()
    cleaned = ms.current_mesh().face_number()
    if cleaned > target_faces:
        log.info("scene mesh: decimating %d faces to %d (MeshLab's progress below)", cleaned, target_faces)
        ms.set_verbosity(True)  # MeshLab prints its progress to the console, which run_stage sends to the log
        with heartbeat(f"scene mesh: decimating to {target_faces} faces"):  # MeshLab's lines carry no time
            ms.meshing_decimation_quadric_edge_collapse(
                targetfacenum=target_faces,
                preservenormal=True,
                preserveboundary=True,
                planarquadric=True,
                autoclean=True,
            )
        ms.set_verbosity(False)
    mesh = ms.current_mesh()
    stats = {
        "faces_raw": before,
        "faces_cleaned": cleaned,
        "faces": mesh.face_number(),
        "vertices": mesh.vertex_number(),
    }
    return mesh.vertex_matrix().copy(), mesh.face_matrix().copy(), stats


def floor_height(vertices: np.ndarray, faces: np.ndarray, bin_m: float = 0.02) -> float:
    """Height of the floor: the lowest strongly populated level of upward-facing area."""
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    up = normal[:, 2] / np.maximum(2 * area, 1e-12)
    z = tri[:, :, 2].mean(axis=1)
    sel = up > 0.9  # facing up (TSDF meshes face the observed free space)
    if not sel.any():
        return float(np.percentile(vertices[:, 2], 1))
    bins = np.arange(z[sel].min() - bin_m, z[sel].max() + 2 * bin_m, bin_m)
    hist, edges = np.histogram(z[sel], bins=bins, weights=area[sel])
    populated = np.where(hist >= 0.2 * hist.max())[0]
    k = populated[0]
    return float(0.5 * (edges[k] + edges[k + 1]))


def height_map(vertices: np.ndarray, faces: np.ndarray, cell_m: float, max_above_floor_m: float) -> dict:
    """Max surface height per grid cell, from vertical rays cast down from below the ceiling.

    Rays start ``max_above_floor_m`` above the floor so ceilings and lamps are ignored.
    Cells where nothing is hit hold NaN.
    """
    floor = floor_height(vertices, faces)
    lo, hi = vertices[:, :2].min(0), vertices[:, :2].max(0)
    nx = int(np.ceil((hi[0] - lo[0]) / cell_m)) + 1
    ny = int(np.ceil((hi[1] - lo[1]) / cell_m)) + 1
    xs = lo[0] + cell_m * np.arange(nx)
    ys = lo[1] + cell_m * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys, indexing="xy")  # (ny, nx)
    start = floor + max_above_floor_m
    rays = np.stack([gx, gy, np.full_like(gx, start), np.zeros_like(gx), np.zeros_like(gx), -np.ones_like(gx)], -1)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.t.geometry.TriangleMesh(
            o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.int32))
        )
    )
    t_hit = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    height = np.where(np.isfinite(t_hit), start - t_hit, np.nan).astype(np.float32)
    return {
        "height": height,
        "x": xs.astype(np.float32),
        "y": ys.astype(np.float32),
        "cell_m": np.float32(cell_m),
        "floor_z": np.float32(floor),
    }
