"""Convex scene colliders (MuJoCo): time, hull count and how well they match the mesh.

  ./run python bench/scene_colliders.py [MESH] [--method coacd|slabs] [--tile 1.5]

The decomposition's parameters are the export_scene rule's (export.colliders: config.yaml over
the schema's defaults); --method and --tile override its method and tile size.

- false solid: sample points in free space that fall inside a hull. Free space, from the
  mesh's height map: points 0.9-2.0 m above the floor, more than 0.15 m from the mesh and
  higher than 0.15 m above everything below them; and points 0.05-0.3 m above open floor
  (no surface within 0.3 m more than 3 cm above the floor).
- missing solid: points on upward-facing surfaces (floor; seats, beds, steps) more than
  2 cm outside every hull; and the hull top's height above each point (float > 0, sink < 0).
- rest height: spheres (r 0.1 m) dropped in MuJoCo onto flat spots of the height map,
  their resting centre minus (surface + r).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import mujoco
import numpy as np
import open3d as o3d
from scipy.spatial import ConvexHull, QhullError

from _common import ROOT, checkout_config, print_table
from capture4d.scene.evaluate import sample_surface
from capture4d.scene.mesh import height_map
from capture4d.scene.ply import read_mesh
from capture4d.settings import ExportScene, from_config
from capture4d.sim.scene import DECOMPOSITIONS, scene_mjcf

RADIUS = 0.1


def _window(grid: np.ndarray, k: int, fill: float) -> np.ndarray:
    """(ny, nx, 2k+1, 2k+1) neighbourhoods of each cell, NaN and outside set to ``fill``."""
    padded = np.pad(np.nan_to_num(grid, nan=fill), k, constant_values=fill)
    return np.lib.stride_tricks.sliding_window_view(padded, (2 * k + 1, 2 * k + 1))


def _distance(vertices, faces, points) -> np.ndarray:
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))
    return scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy()


def free_points(vertices, faces, hmap) -> tuple[np.ndarray, np.ndarray]:
    """(high, low) free-space sample points."""
    floor, height = float(hmap["floor_z"]), hmap["height"]
    gx, gy, gz = np.meshgrid(hmap["x"][::2], hmap["y"][::2], floor + np.linspace(0.9, 2.0, 12))
    below = height[::2, ::2, None]
    keep = np.isfinite(below) & (below < gz - 0.15)
    high = np.stack([gx[keep], gy[keep], gz[keep]], 1)
    high = high[_distance(vertices, faces, high) > 0.15]
    open_floor = _window(height, int(round(0.3 / float(hmap["cell_m"]))), np.inf).max(axis=(2, 3)) < floor + 0.03
    gx, gy = np.meshgrid(hmap["x"], hmap["y"])
    low = np.concatenate(
        [
            np.stack([gx[open_floor], gy[open_floor], np.full(open_floor.sum(), floor + h)], 1)
            for h in (0.05, 0.1, 0.2, 0.3)
        ]
    )
    return high, low


def hull_planes(vertices: np.ndarray) -> tuple[np.ndarray, bool]:
    """A hull's face planes (``ConvexHull.equations``), and whether the hull is flat: CoACD can
    return a hull whose points all lie in a plane (a floor patch), which Qhull rejects; its planes
    are then those of the joggled points (``QJ``), a slab about 1e-11 m thick."""
    try:
        return ConvexHull(vertices).equations, False
    except QhullError:
        return ConvexHull(vertices, qhull_options="QJ").equations, True


def inside_any(planes, points) -> np.ndarray:
    """Per point: strictly inside one of the hulls (``ConvexHull.equations`` each)."""
    inside = np.zeros(len(points), bool)
    for eq in planes:
        inside |= (points @ eq[:, :3].T + eq[:, 3] < -1e-9).all(axis=1)
    return inside


def hull_top(planes, points) -> np.ndarray:
    """Per point: the top of the highest hull on the vertical line through it that reaches
    down to 5 cm above the point or lower, minus the point's height (-inf: none)."""
    top = np.full(len(points), -np.inf)
    for eq in planes:
        rhs = -eq[:, 3] - points[:, :2] @ eq[:, :2].T  # inside: n_z z <= rhs for every plane
        nz = eq[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = rhs / nz
        z_hi = np.where(nz > 1e-9, bound, np.inf).min(axis=1)
        z_lo = np.where(nz < -1e-9, bound, -np.inf).max(axis=1)
        hit = (np.where(np.abs(nz) <= 1e-9, rhs, 0) >= 0).all(axis=1) & (z_lo <= z_hi)
        hit &= z_lo <= points[:, 2] + 0.05
        top = np.where(hit, np.maximum(top, z_hi), top)
    return top - points[:, 2]


def outside_distance(hulls, planes, points) -> np.ndarray:
    """Distance from each point to the union of the hulls (0 inside)."""
    offsets = np.cumsum([0] + [len(V) for V, _ in hulls[:-1]])
    vertices = np.concatenate([V for V, _ in hulls])
    faces = np.concatenate([F + o for (_, F), o in zip(hulls, offsets)])
    inside = np.zeros(len(points), bool)
    for eq in planes:
        inside |= (points @ eq[:, :3].T + eq[:, 3] <= 0).all(axis=1)
    return np.where(inside, 0.0, _distance(vertices, faces, points))


def rest_heights(xml: str, hmap, count: int, rng) -> np.ndarray:
    """Drop spheres on flat spots of the height map; resting centre - (surface + r)."""
    height = hmap["height"]
    k = int(np.ceil(RADIUS / float(hmap["cell_m"])))
    flat = _window(height, k, np.inf).max(axis=(2, 3)) - _window(height, k, -np.inf).min(axis=(2, 3)) < 0.01
    iy, ix = np.nonzero(flat)
    pick = rng.choice(len(iy), size=min(count, len(iy)), replace=False)
    spots = np.stack([hmap["x"][ix[pick]], hmap["y"][iy[pick]], height[iy[pick], ix[pick]]], 1)
    bodies = "".join(
        f'<body pos="{x} {y} {z + RADIUS + 0.1}"><freejoint/><geom type="sphere" size="{RADIUS}" '
        'contype="0" conaffinity="1" condim="6" friction="1 0.05 0.05"/></body>'
        for x, y, z in spots
    )
    model = mujoco.MjModel.from_xml_string(xml.replace("</worldbody>", bodies + "</worldbody>"))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=int(1.5 / model.opt.timestep))
    return data.qpos.reshape(-1, 7)[:, 2] - (spots[:, 2] + RADIUS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mesh", nargs="?", default=str(ROOT / "results/demo/scene/mesh.ply"))
    settings = from_config(ExportScene, checkout_config())
    parser.add_argument("--method", choices=sorted(DECOMPOSITIONS), default=settings.method)
    parser.add_argument("--tile", type=float, default=settings.tile_m)
    parser.add_argument("--spheres", type=int, default=200)
    args = parser.parse_args()
    settings = dataclasses.replace(settings, method=args.method, tile_m=args.tile)
    rng = np.random.default_rng(0)
    vertices, faces = read_mesh(args.mesh)

    start = time.perf_counter()
    hulls = DECOMPOSITIONS[settings.method](
        vertices, faces, target_faces=settings.target_faces, tile_m=settings.tile_m, **settings.method_settings()
    )
    decompose_s = time.perf_counter() - start
    start = time.perf_counter()
    xml = scene_mjcf(hulls)
    model = mujoco.MjModel.from_xml_string(xml)
    load_s = time.perf_counter() - start

    planes, flat = zip(*(hull_planes(V) for V, _ in hulls))
    hmap = height_map(vertices, faces, 0.05, 2.0)
    high, low = free_points(vertices, faces, hmap)
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    up = normal[:, 2] > 0.9 * np.linalg.norm(normal, axis=1)
    surface = sample_surface(vertices, faces[up], 20000, rng)
    on_floor = surface[:, 2] < float(hmap["floor_z"]) + 0.05
    top = hull_top(planes, surface)
    outside = outside_distance(hulls, planes, surface)
    rest = rest_heights(xml, hmap, args.spheres, rng)

    print_table(
        f"Scene colliders ({args.method}) for {args.mesh} ({len(faces)} faces)",
        ("decompose_s", "mjcf+load_s", "hulls", "flat_hulls", "mesh_geoms", "mean_hull_verts"),
        [(decompose_s, load_s, len(hulls), sum(flat), model.ngeom, np.mean([len(V) for V, _ in hulls]))],
    )
    print_table(
        "False solid: free-space points inside a hull",
        ("points", "count", "inside_%"),
        [
            (name, len(p), 100 * inside_any(planes, p).mean())
            for name, p in (("0.9-2.0 m", high), ("0.05-0.3 m over open floor", low))
        ],
    )
    rows = [
        (
            name,
            int(sel.sum()),
            100 * (outside[sel] > 0.02).mean(),
            100 * np.percentile(outside[sel], 99),
            100 * outside[sel].max(),
            *(100 * np.percentile(top[sel], [5, 50, 95])),
        )
        for name, sel in (("floor", on_floor), ("raised (seat, bed, step...)", ~on_floor))
    ]
    print_table(
        "Missing solid: upward surface points outside every hull; hull top above the surface",
        ("surface", "points", "outside>2cm_%", "out_p99_cm", "out_max_cm", "top_p5_cm", "top_median_cm", "top_p95_cm"),
        rows,
    )
    print_table(
        "Spheres (r 0.1 m) dropped on flat spots: rest height error",
        ("spheres", "median_cm", "p5_cm", "p95_cm", "|err|>2cm_%"),
        [(len(rest), 100 * np.median(rest), *(100 * np.percentile(rest, [5, 95])), 100 * (np.abs(rest) > 0.02).mean())],
    )


if __name__ == "__main__":
    main()
