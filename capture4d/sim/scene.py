"""The scene mesh for simulators: an OBJ with a URDF (IsaacGym, PyBullet) and convex
colliders in an MJCF (MuJoCo, which collides every mesh geom as its convex hull).

The scene is a thin, open, oriented surface (TSDF meshes face the observed free space).
Two decompositions keep free space free: :func:`coacd_decomposition` (the default, as
the release) runs CoACD tile by tile, each tile closed into a thin solid; and
:func:`slab_decomposition` cuts the surface into nearly flat patches and turns each into
a prism that reaches ``flatness_m`` at most into free space and ``thickness_m`` behind
the surface, much faster but standing on the highest vertex of each patch (further above
a floor than CoACD's hulls). CoACD on the whole room at once fills free
space: a hull over the floor and a wall fills the corner between them.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from pathlib import Path

import coacd
import numpy as np
import open3d as o3d
from scipy.spatial import ConvexHull, QhullError, cKDTree

from ..io import atomic_path
from ..logs import Progress

log = logging.getLogger(__name__)

FRICTION = (1.0, 0.005, 0.0001)  # sliding, torsional, rolling (as the humanoid's geoms)
MIN_WIDTH_M = 1e-3  # flat hulls are thickened to this


def write_obj(path: str | Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """A Wavefront OBJ of the mesh, in the world frame (Z up), written atomically."""
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in np.asarray(vertices, float)]
    lines += [f"f {a} {b} {c}" for a, b, c in np.asarray(faces, int) + 1]
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")


def scene_urdf(obj_filename: str, name: str = "scene") -> str:
    """URDF text of one static link whose visual and collision are the OBJ mesh.

    Mass 0 makes PyBullet keep the link fixed, and ``concave="yes"`` makes it collide
    with the triangles rather than their convex hull. IsaacGym needs ``fix_base_link`` and
    collides a URDF mesh as its convex hull; give it the OBJ's triangles with
    ``add_triangle_mesh`` instead.
    """
    robot = ET.Element("robot", name=name)
    link = ET.SubElement(robot, "link", name=name)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "mass", value="0")
    ET.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0")
    extras: tuple[tuple[str, dict[str, str]], ...] = (("visual", {}), ("collision", {"concave": "yes"}))
    for tag, extra in extras:
        element = ET.SubElement(link, tag, extra)
        ET.SubElement(element, "origin", xyz="0 0 0", rpy="0 0 0")
        geometry = ET.SubElement(element, "geometry")
        ET.SubElement(geometry, "mesh", filename=obj_filename, scale="1 1 1")
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def _triangles(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Corners (F, 3, 3), unit normals and areas of the triangles that are not degenerate."""
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    keep = area > 1e-10
    tri, cross, area = tri[keep], cross[keep], area[keep]
    return tri, cross / (2 * area[:, None]), area


def slab_decomposition(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    target_faces: int,
    tile_m: float,
    flatness_m: float,
    max_gap_m: float,
    thickness_m: float,
    min_part_m: float,
    noise_m2: float,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convex parts (vertices, outward triangles) covering the oriented surface mesh.

    The mesh is simplified to ``target_faces`` (quadric decimation) and its triangles are
    grouped by ``tile_m`` xy tiles. Heights are taken along a group's mean normal (towards
    free space). A group becomes a part when its triangles lie within a band of
    ``flatness_m`` about their median height, bar ``noise_m2`` of area (spikes, dents),
    and no point of its outline's convex hull is farther than ``max_gap_m`` from its
    triangles (holes and notches such as doorways stay open); otherwise it is split in two
    (:func:`_split`). The part is the prism over the outline, from the band's highest vertex
    down to ``thickness_m`` below its lowest. Groups under ``min_part_m`` across become the
    hull of their vertices and of those moved ``thickness_m`` back; groups of less than
    ``noise_m2`` that would need splitting are dropped as noise. Neighbouring parts share
    their boundary edges, so no gaps open between them.
    """
    tri, unit, area = _triangles(*_simplified(vertices, faces, target_faces))
    if not len(tri):
        return []
    owner, samples = _area_samples(tri, area, max_gap_m / 3)
    centre = tri.mean(axis=1)
    stack = _tiles(centre, tile_m)
    parts = []
    while stack:
        ids = stack.pop()
        normal = _mean_normal(unit[ids], area[ids])
        basis = np.stack(_plane_basis(normal), axis=1)
        points = tri[ids].reshape(-1, 3)
        height = (points @ normal).reshape(-1, 3)
        try:
            outline = ConvexHull(points @ basis)
        except QhullError:
            continue  # a sliver: nothing to stand on
        if np.linalg.norm(np.ptp(points, axis=0)) <= min_part_m:
            parts.append(_convex_hull(np.concatenate([points, points - thickness_m * normal])))
            continue
        middle = _weighted_median(height.mean(axis=1), area[ids])
        inlier = (np.abs(height - middle) <= flatness_m / 2).all(axis=1)
        if len(ids) == 1 or (
            area[ids][~inlier].sum() <= noise_m2
            and _gap(samples[np.isin(owner, ids)] @ basis, outline, max_gap_m / 3) <= max_gap_m
        ):
            parts.append(
                _prism(points[outline.vertices], normal, height[inlier] if inlier.any() else height, thickness_m)
            )
            continue
        if area[ids].sum() <= noise_m2:
            continue  # scattered specks of noise
        stack += _split(ids, unit[ids], area[ids], centre[ids] @ basis, centre[ids] @ normal, flatness_m)
    return parts


def coacd_decomposition(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    target_faces: int,
    tile_m: float,
    thickness_m: float,
    threshold: float,
    resolution: int,
    mcts_iterations: int,
    mcts_nodes: int,
    mcts_max_depth: int,
    seed: int,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """CoACD's approximate convex decomposition, run tile by tile.

    CoACD's concavity threshold is relative to the input's bounding box, so on a whole
    room even 0.1 lets hulls bridge floor and walls and fill free space above the open
    floor. Cut into
    ``tile_m`` xy tiles of the simplified mesh (by triangle centre, so neighbouring tiles
    share edges), each tile's pieces stay close to the surface. CoACD decomposes solids:
    each open tile is closed by :func:`closed_shell` (``thickness_m`` behind the surface)
    rather than by CoACD's own manifold remeshing, whose voxel shell stands a third of a
    voxel proud of the surface. The
    other parameters are CoACD's own, set lower than its defaults for speed.
    """
    coacd.set_log_level("error")
    simple_v, simple_f = _simplified(vertices, faces, target_faces)
    hulls: list[tuple[np.ndarray, np.ndarray]] = []
    tiles = _tiles(simple_v[simple_f].mean(axis=1), tile_m)
    progress = Progress("colliders: CoACD", len(tiles), unit="tiles")
    for tile, ids in enumerate(tiles):
        progress(tile, hulls=len(hulls))
        used, local = np.unique(simple_f[ids], return_inverse=True)
        shell_v, shell_f = closed_shell(simple_v[used], local.reshape(-1, 3), thickness_m)
        parts = coacd.run_coacd(
            coacd.Mesh(shell_v, shell_f),
            threshold=threshold,
            preprocess_mode="off",
            resolution=resolution,
            mcts_iterations=mcts_iterations,
            mcts_nodes=mcts_nodes,
            mcts_max_depth=mcts_max_depth,
            seed=seed,
        )
        hulls += [(np.asarray(v, float), np.asarray(f, np.int64)) for v, f in parts]
    progress.done(len(tiles), hulls=len(hulls))
    return hulls


def closed_shell(vertices: np.ndarray, faces: np.ndarray, thickness_m: float) -> tuple[np.ndarray, np.ndarray]:
    """An oriented open surface made a solid: the surface, a copy of it ``thickness_m``
    behind (along the vertex normals) with its triangles reversed, and a wall of two
    triangles on each boundary edge joining the two."""
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(np.asarray(vertices, float)), o3d.utility.Vector3iVector(np.asarray(faces, np.int32))
    )
    mesh.compute_vertex_normals()
    back = np.asarray(mesh.vertices) - thickness_m * np.asarray(mesh.vertex_normals)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, edge_id, uses = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True, return_counts=True)
    a, b = edges[uses[edge_id.ravel()] == 1].T  # boundary edges, as their triangle runs them
    n = len(vertices)
    walls = np.concatenate([np.c_[b, a, a + n], np.c_[b, a + n, b + n]])
    return np.concatenate([vertices, back]), np.concatenate([faces, faces[:, ::-1] + n, walls])


def _simplified(vertices: np.ndarray, faces: np.ndarray, target_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """The mesh decimated (quadric edge collapse) to at most ``target_faces``."""
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(np.asarray(vertices, float)), o3d.utility.Vector3iVector(np.asarray(faces, np.int32))
    )
    if len(mesh.triangles) > target_faces:
        mesh = mesh.simplify_quadric_decimation(target_faces)
    return np.asarray(mesh.vertices), np.asarray(mesh.triangles)


def _tiles(centres: np.ndarray, tile_m: float) -> list[np.ndarray]:
    """Indices of the triangles (by their centres (N, 3)) in each ``tile_m`` xy tile."""
    tile = np.floor((centres[:, :2] - centres[:, :2].min(axis=0)) / tile_m).astype(int)
    _, group = np.unique(tile, axis=0, return_inverse=True)
    order = np.argsort(group, kind="stable")
    return np.split(order, np.flatnonzero(np.diff(group[order])) + 1)


def _mean_normal(unit: np.ndarray, area: np.ndarray) -> np.ndarray:
    """The area-weighted mean of unit normals; the largest triangle's where opposite faces cancel."""
    normal = (area[:, None] * unit).sum(axis=0)
    if np.linalg.norm(normal) < 1e-6 * area.sum():
        normal = unit[np.argmax(area)]
    return normal / np.linalg.norm(normal)


def _prism(corners: np.ndarray, normal: np.ndarray, band: np.ndarray, thickness_m: float):
    """The convex prism over the outline ``corners`` (projected on the plane of ``normal``), from the
    highest of the ``band`` heights down to ``thickness_m`` below the lowest."""
    ring = corners - np.outer(corners @ normal, normal)
    return _convex_hull(np.concatenate([ring + band.max() * normal, ring + (band.min() - thickness_m) * normal]))


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    order = np.argsort(values)
    return float(values[order][np.searchsorted(np.cumsum(weights[order]), 0.5 * weights.sum())])


def _area_samples(tri: np.ndarray, area: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Random points on the triangles, one per ``step`` squared of area and at least one
    each: (triangle index, point)."""
    owner = np.repeat(np.arange(len(tri)), np.ceil(area / step**2).astype(int))
    r = np.random.default_rng(0).random((2, len(owner)))
    r[:, r.sum(axis=0) > 1] = 1 - r[:, r.sum(axis=0) > 1]
    t = tri[owner]
    return owner, t[:, 0] + r[0, :, None] * (t[:, 1] - t[:, 0]) + r[1, :, None] * (t[:, 2] - t[:, 0])


def _plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors u, w with u x w = normal."""
    helper = np.eye(3)[np.argmin(np.abs(normal))]
    u = np.cross(helper, normal)
    u /= np.linalg.norm(u)
    return u, np.cross(normal, u)


def _gap(flat: np.ndarray, outline: ConvexHull, step: float) -> float:
    """The largest distance from a point of the 2D outline (a grid of ``step``) to ``flat``."""
    lo, hi = outline.min_bound, outline.max_bound
    grid = np.stack(np.meshgrid(*(np.arange(a, b + step, step) for a, b in zip(lo, hi))), -1).reshape(-1, 2)
    grid = grid[(grid @ outline.equations[:, :2].T + outline.equations[:, 2] <= 0).all(axis=1)]
    return float(cKDTree(flat).query(grid)[0].max()) if len(grid) else 0.0


def _split(
    ids: np.ndarray, unit: np.ndarray, area: np.ndarray, flat: np.ndarray, height: np.ndarray, layer_m: float
) -> list[np.ndarray]:
    """Two groups of triangles (normals, in-plane and normal coordinates of their centres):
    by normal (2-means) where the two means differ by more than 20 degrees and each holds
    5% of the area or more; else by height (area-weighted Otsu) where the two mean
    heights differ by more than ``layer_m`` (a table top over the floor); else at the
    area median across the principal axis of the in-plane centres."""
    mean = (area[:, None] * unit).sum(axis=0) / area.sum()
    spread = np.linalg.svd(np.sqrt(area)[:, None] * (unit - mean), full_matrices=False)[2][0]
    side = (unit - mean) @ spread > 0
    for _ in range(10):
        if side.all() or not side.any():
            break
        means = np.stack([(area[s, None] * unit[s]).sum(axis=0) for s in (~side, side)])
        means /= np.linalg.norm(means, axis=1, keepdims=True)
        side = (unit @ means[1]) > (unit @ means[0])
    share = area[side].sum() / area.sum()
    if 0.05 <= share <= 0.95 and means[0] @ means[1] < np.cos(np.radians(20)):
        return [ids[~side], ids[side]]

    order = np.argsort(height)
    below = np.cumsum(area[order])[:-1]
    above = area.sum() - below
    moment = np.cumsum(area[order] * height[order])
    separation = (moment[-1] - moment[:-1]) / above - moment[:-1] / below
    k = np.argmax(below * above * separation**2)
    if separation[k] > layer_m:
        return [ids[order[: k + 1]], ids[order[k + 1 :]]]

    offset = flat - flat.mean(axis=0)
    order = np.argsort(offset @ np.linalg.svd(offset, full_matrices=False)[2][0])
    half = np.clip(np.searchsorted(np.cumsum(area[order]), 0.5 * area.sum()), 1, len(ids) - 1)
    return [ids[order[:half]], ids[order[half:]]]


def _convex_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull's corners and triangles, wound outwards."""
    hull = ConvexHull(points)
    index = np.full(len(points), -1)
    index[hull.vertices] = np.arange(len(hull.vertices))
    V, F = points[hull.vertices], index[hull.simplices]
    t = V[F]
    inward = (np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]) * hull.equations[:, :3]).sum(axis=1) < 0
    F[inward] = F[inward][:, ::-1]
    return V, F


def _solid_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The hull of ``points``, thickened to ``MIN_WIDTH_M`` where they are (nearly)
    coplanar; None where they are (nearly) collinear or too few."""
    points = np.asarray(points, float).reshape(-1, 3)
    if len(points) < 3:
        return None
    _, s, vt = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
    if s[1] < MIN_WIDTH_M * np.sqrt(len(points)):
        return None
    if np.ptp(points @ vt[2]) < MIN_WIDTH_M:
        points = np.concatenate([points + 0.5 * MIN_WIDTH_M * vt[2], points - 0.5 * MIN_WIDTH_M * vt[2]])
    try:
        return _convex_hull(points)
    except QhullError:
        return None


DECOMPOSITIONS = {"coacd": coacd_decomposition, "slabs": slab_decomposition}


def scene_mjcf(hulls: list[tuple[np.ndarray, np.ndarray]], name: str = "scene") -> str:
    """MJCF text of one static body with a mesh geom per convex hull (meshes inline).

    Each hull is rebuilt from its vertices; flat ones are thickened to ``MIN_WIDTH_M``, and
    those with fewer than three non-collinear vertices are left out (logged with their count).
    """
    root = ET.Element("mujoco", model=name)
    asset = ET.SubElement(root, "asset")
    body = ET.SubElement(ET.SubElement(root, "worldbody"), "body", name=name)
    dropped = 0
    for vertices, _ in hulls:
        solid = _solid_hull(vertices)
        if solid is None:
            dropped += 1
            continue
        V, F = solid
        mesh = f"{name}_{len(asset)}"
        ET.SubElement(
            asset,
            "mesh",
            name=mesh,
            vertex=" ".join(f"{x:.6f}" for x in V.ravel()),
            face=" ".join(str(i) for i in F.ravel()),
        )
        ET.SubElement(
            body,
            "geom",
            name=mesh,
            type="mesh",
            mesh=mesh,
            contype="1",
            conaffinity="1",
            condim="3",
            friction=" ".join(f"{f:g}" for f in FRICTION),
        )
    if dropped:
        log.warning("scene_mjcf: left out %d of %d hulls with collinear or too few vertices", dropped, len(hulls))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"
