import logging
from dataclasses import asdict
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import open3d as o3d
import pytest
from scipy.spatial import ConvexHull

from capture4d.sim.scene import DECOMPOSITIONS, closed_shell, scene_mjcf, scene_urdf, write_obj
from capture4d.settings import ExportScene, defaults


def _grid(corner, e1, e2, cells: int) -> tuple[np.ndarray, np.ndarray]:
    """A rectangle of cells x cells quads, two triangles each, facing e1 x e2."""
    s = np.linspace(0, 1, cells + 1)
    a, b = np.meshgrid(s, s, indexing="ij")
    vertices = np.asarray(corner) + a.reshape(-1, 1) * e1 + b.reshape(-1, 1) * e2
    i = np.arange(cells)[:, None] * (cells + 1) + np.arange(cells)[None, :]
    i = i.ravel()
    faces = np.concatenate([np.stack([i, i + cells + 1, i + cells + 2], 1), np.stack([i, i + cells + 2, i + 1], 1)])
    return vertices, faces


@pytest.fixture(scope="module")
def room() -> tuple[np.ndarray, np.ndarray]:
    """An open 3 x 3 x 2.5 m room (floor and walls facing in, a doorway at y 1.0-1.9, z 0-2 in
    the x = 0 wall) with a 0.5 m cube on the floor at x, y 1.0-1.5 (faces out, no bottom),
    with 2 mm noise like a reconstruction."""
    X, Y, Z = np.eye(3)
    rectangles = [
        ((0, 0, 0), 3 * X, 3 * Y),
        ((0, 0, 0), 2.5 * Z, 3 * X),
        ((0, 3, 0), 3 * X, 2.5 * Z),
        ((0, 0, 0), 1.0 * Y, 2.5 * Z),
        ((0, 1.9, 0), 1.1 * Y, 2.5 * Z),
        ((0, 1.0, 2.0), 0.9 * Y, 0.5 * Z),
        ((3, 0, 0), 2.5 * Z, 3 * Y),
        ((1, 1, 0.5), 0.5 * X, 0.5 * Y),
        ((1, 1, 0), 0.5 * X, 0.5 * Z),
        ((1, 1.5, 0), 0.5 * Z, 0.5 * X),
        ((1, 1, 0), 0.5 * Z, 0.5 * Y),
        ((1.5, 1, 0), 0.5 * Y, 0.5 * Z),
    ]
    vertices, faces = [], []
    for corner, e1, e2 in rectangles:
        v, f = _grid(corner, e1, e2, max(int(round(np.linalg.norm(e1) / 0.1)), 1))
        faces.append(f + sum(len(x) for x in vertices))
        vertices.append(v)
    vertices = np.concatenate(vertices)
    return vertices + np.random.default_rng(0).normal(0, 0.002, vertices.shape), np.concatenate(faces)


@pytest.fixture(scope="module", params=sorted(DECOMPOSITIONS))
def hulls(request, room):
    colliders = defaults(ExportScene)
    own = asdict(colliders.coacd if request.param == "coacd" else colliders.slabs)
    return DECOMPOSITIONS[request.param](*room, target_faces=colliders.target_faces, tile_m=colliders.tile_m, **own)


def _inside_any(hulls, points: np.ndarray) -> np.ndarray:
    inside = np.zeros(len(points), bool)
    for vertices, _ in hulls:
        eq = ConvexHull(vertices).equations
        inside |= (points @ eq[:, :3].T + eq[:, 3] <= 0).all(axis=1)
    return inside


def test_obj_round_trip(tmp_path, room):
    vertices, faces = room
    write_obj(tmp_path / "scene.obj", vertices, faces)
    mesh = o3d.io.read_triangle_mesh(str(tmp_path / "scene.obj"))
    assert len(mesh.vertices) == len(vertices)  # Open3D numbers them in first-use order
    np.testing.assert_allclose(np.asarray(mesh.vertices)[np.asarray(mesh.triangles)], vertices[faces], atol=1e-6)


def test_urdf_references_the_obj():
    robot = ET.fromstring(scene_urdf("scene.obj", name="room"))
    assert robot.tag == "robot" and robot.get("name") == "room"
    (link,) = robot.findall("link")
    meshes = [link.find(f"{tag}/geometry/mesh") for tag in ("visual", "collision")]
    assert [m.get("filename") for m in meshes] == ["scene.obj", "scene.obj"]
    assert link.find("inertial/mass").get("value") == "0"


def test_decomposition_keeps_free_space_free(hulls):
    assert 6 <= len(hulls) <= 200
    g = np.linspace(0.3, 2.7, 25)
    gx, gy = np.meshgrid(g, g)
    middle = np.stack([gx.ravel(), gy.ravel()], 1)
    high = np.concatenate([np.column_stack([middle, np.full(len(middle), z)]) for z in (0.8, 1.0, 1.5, 2.2)])
    assert not _inside_any(hulls, high).any()
    clear = (np.abs(middle - 1.25) > 0.35).any(axis=1)  # 0.1 m or more beside the cube
    low = np.column_stack([middle[clear], np.full(clear.sum(), 0.05)])
    on_cube = np.array([[1.25, 1.25, 0.55], [1.1, 1.4, 0.55]])
    y, z = np.meshgrid(np.linspace(1.1, 1.8, 8), np.linspace(0.1, 1.9, 10))
    doorway = np.concatenate([np.column_stack([np.full(y.size, x), y.ravel(), z.ravel()]) for x in (-0.02, 0.0, 0.02)])
    assert not _inside_any(hulls, np.concatenate([low, on_cube, doorway])).any()
    # and the surfaces are solid: just below the floor and the cube's top
    assert _inside_any(hulls, np.array([[0.5, 2.5, -0.01], [2.5, 0.5, -0.01], [1.25, 1.25, 0.49]])).all()


def test_hull_tops_lie_on_the_surface(hulls):
    # What a foot or a seated body rests on: the colliders' top over the floor (z 0) and
    # the cube (z 0.5), against the reconstruction's 2 mm noise (slabs stand on the highest
    # vertex of their band; CoACD's own manifold remeshing stood 1.2 cm proud).
    scene = o3d.t.geometry.RaycastingScene()
    for vertices, faces in hulls:
        scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))
    rng = np.random.default_rng(1)
    floor = rng.uniform([0.2, 2.0], [2.8, 2.8], (200, 2))
    cube = rng.uniform([1.05, 1.05], [1.45, 1.45], (100, 2))
    xy = np.concatenate([floor, cube])
    rays = np.column_stack([xy, np.full(len(xy), 2.4), np.zeros((len(xy), 2)), -np.ones(len(xy))])
    top = 2.4 - scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    surface = np.r_[np.zeros(len(floor)), np.full(len(cube), 0.5)]
    assert np.abs(np.median(top - surface)) < 0.006
    assert np.percentile(np.abs(top - surface), 95) < 0.01


def test_closed_shell_of_an_open_surface():
    vertices, faces = _grid((0, 0, 0), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), 4)  # facing +z
    shell_v, shell_f = closed_shell(vertices, faces, 0.05)
    edges = np.sort(np.concatenate([shell_f[:, [0, 1]], shell_f[:, [1, 2]], shell_f[:, [2, 0]]]), axis=1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    assert (uses == 2).all()  # closed: every edge between two triangles
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(shell_v), o3d.utility.Vector3iVector(shell_f))
    assert mesh.is_orientable() and mesh.is_watertight()
    assert mesh.get_volume() == pytest.approx(0.05, rel=1e-6)  # 1 m^2 x 5 cm, the outside out
    np.testing.assert_allclose(shell_v[len(vertices) :, 2], -0.05)  # behind the surface, not in front


def test_spheres_rest_on_the_floor_and_the_cube(hulls, tmp_path):
    radius = 0.1
    spots = [(1.25, 1.25, 0.5), (1.1, 1.4, 0.5), (2.3, 2.3, 0.0), (0.4, 2.6, 0.0)]
    bodies = "".join(
        f'<body pos="{x} {y} {z + radius + 0.2}"><freejoint/><geom type="sphere" size="{radius}" '
        f'contype="2" conaffinity="1" condim="6" friction="1 0.05 0.05"/></body>'  # no rolling away
        for x, y, z in spots
    )
    path = tmp_path / "scene.xml"
    path.write_text(scene_mjcf(hulls).replace("</worldbody>", bodies + "</worldbody>"))
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nmesh == len(hulls)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=int(1.5 / model.opt.timestep))
    rest = data.qpos.reshape(-1, 7)[:, :3]
    np.testing.assert_allclose(rest[:, 2], [z + radius for *_, z in spots], atol=0.02)
    np.testing.assert_allclose(rest[:, :2], [s[:2] for s in spots], atol=0.02)
    assert np.abs(data.qvel).max() < 0.05


def test_mjcf_thickens_flat_hulls_and_drops_degenerate_ones(caplog):
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    square = cube[cube[:, 2] == 0]
    hulls = [
        (cube, None),
        (square, None),
        (square[:3], None),
        (np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2.0]]), None),
        (cube[:2], None),
        (np.zeros((0, 3)), None),
    ]
    with caplog.at_level(logging.WARNING):
        model = mujoco.MjModel.from_xml_string(scene_mjcf(hulls, name="props"))
    assert model.ngeom == 3 and model.body("props").id == 1
    assert (model.geom_contype == 1).all() and (model.geom_conaffinity == 1).all()
    assert "left out 3 of 6" in caplog.text
