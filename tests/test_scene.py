import json

import numpy as np
import pytest

from capture4d.demo.render import Renderer
from capture4d.demo.room import build_room
from capture4d.demo.scan import write_scan
from capture4d.geometry import OPENGL_TO_OPENCV
from capture4d.io import InputError
from capture4d.scene.evaluate import mesh_accuracy, sample_surface, visible_from
from capture4d.scene.frames import read_scan, scan_from_json
from capture4d.scene.mesh import clean_and_simplify, floor_height, height_map
from capture4d.scene.tsdf import fuse


@pytest.fixture(scope="module")
def room():
    return build_room(3)


@pytest.fixture(scope="module")
def scan_dir(tmp_path_factory, room):
    folder = tmp_path_factory.mktemp("scan") / "scene"
    write_scan(room, Renderer(room), folder, 12, np.random.default_rng(0))
    return folder


def test_canonical_scan_round_trips(scan_dir):
    scan = read_scan(scan_dir, "room")
    assert len(scan.frames) == 12 and scan.depth_scale == 0.001
    again = scan_from_json(json.loads(json.dumps(scan.to_json(), default=lambda a: a.tolist())))
    np.testing.assert_allclose(again.frames[5].c2w, scan.frames[5].c2w)


def test_nerfstudio_adapter_matches_canonical(scan_dir, tmp_path):
    scan = read_scan(scan_dir, "room")
    frames = [
        {
            "file_path": str(scan_dir / f.image),
            "depth_file_path": str(scan_dir / f.depth),
            "transform_matrix": (f.c2w @ OPENGL_TO_OPENCV).tolist(),
        }
        for f in scan.frames
    ]
    K = scan.frames[0].K
    # nerfstudio's pixel centres are at +0.5 (the first pixel's centre is (0.5, 0.5)), OpenCV's at integers
    (tmp_path / "transforms.json").write_text(
        json.dumps(
            {
                "fl_x": K[0, 0],
                "fl_y": K[1, 1],
                "cx": K[0, 2] + 0.5,
                "cy": K[1, 2] + 0.5,
                "w": 640,
                "h": 480,
                "frames": frames,
            }
        )
    )
    other = read_scan(tmp_path, "room")
    for a, b in zip(scan.frames, other.frames):
        np.testing.assert_allclose(a.c2w, b.c2w, atol=1e-12)
        np.testing.assert_allclose(a.K, b.K)
    assert other.depth_scale == 0.001


def test_scan_errors_name_file_scene_and_field(scan_dir, tmp_path):
    import shutil

    shutil.copytree(scan_dir, tmp_path, dirs_exist_ok=True)
    data = json.loads((scan_dir / "cameras.json").read_text())
    data["frames"][3]["image"] = "images/missing.jpg"
    (tmp_path / "cameras.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match=r"missing\.jpg \(scene 'room', field frames\[3\]\.image\): file not found"):
        read_scan(tmp_path, "room")
    data["frames"][3]["c2w"] = np.diag([1.0, 1.0, -1.0, 1.0]).tolist()
    (tmp_path / "cameras.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match=r"field frames\[3\]\.c2w\): not a rotation \(reflected"):
        read_scan(tmp_path, "room")
    with pytest.raises(InputError, match=r"no cameras.json or transforms.json"):
        read_scan(tmp_path / "nowhere", "room")


def test_tsdf_fusion_recovers_the_room(scan_dir, room):
    scan = read_scan(scan_dir, "room")
    mesh = fuse(scan, "room", voxel_m=0.02, sdf_trunc_m=0.06, depth_trunc_m=4.0)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    rng = np.random.default_rng(0)
    truth_v, truth_f = room.mesh()
    truth = sample_surface(truth_v, truth_f, 40000, rng)
    seen = visible_from(truth, truth_v, truth_f, [(fr.K, fr.c2w, fr.width, fr.height) for fr in scan.frames], 4.0)
    assert 0.1 < seen.mean() < 1.0
    result = mesh_accuracy(sample_surface(v, f, 40000, rng), (v, f), truth[seen], (truth_v, truth_f))
    assert result["chamfer_m"] < 0.015
    assert result["fscore_5cm"] > 0.9


def test_tsdf_refuses_a_scan_without_depth(scan_dir):
    scan = read_scan(scan_dir, "room")
    for frame in scan.frames:
        frame.depth = None
    with pytest.raises(ValueError, match="no depth frames"):
        fuse(scan, "room", 0.05, 0.15, 4.0)


def _floor_and_box():
    from capture4d.demo.room import _box

    verts, faces = [], []
    for lo, hi in (((0, 0, -0.1), (4, 3, 0.0)), ((1, 1, 0), (2, 1.5, 0.45)), ((0, 0, 2.6), (4, 3, 2.7))):
        v, f = _box(lo, hi)
        faces.append(f + sum(len(x) for x in verts))
        verts.append(v)
    return np.concatenate(verts), np.concatenate(faces)


def test_height_map_ignores_the_ceiling():
    v, f = _floor_and_box()
    assert floor_height(v, f) == pytest.approx(0.0, abs=0.02)
    grid = height_map(v, f, cell_m=0.05, max_above_floor_m=2.0)
    x, y, h = grid["x"], grid["y"], grid["height"]
    at = lambda px, py: h[np.argmin(abs(y - py)), np.argmin(abs(x - px))]  # noqa: E731
    assert at(1.5, 1.25) == pytest.approx(0.45, abs=1e-5)
    assert at(3.0, 2.5) == pytest.approx(0.0, abs=1e-5)
    assert h.shape == (len(y), len(x))


def test_clean_and_simplify_drops_specks_and_decimates():
    import open3d as o3d

    sphere = o3d.geometry.TriangleMesh.create_sphere(1.0, resolution=60)
    speck = o3d.geometry.TriangleMesh.create_sphere(0.02, resolution=5).translate((3, 0, 0))
    v = np.concatenate([np.asarray(sphere.vertices), np.asarray(speck.vertices)])
    f = np.concatenate([np.asarray(sphere.triangles), np.asarray(speck.triangles) + len(sphere.vertices)])
    v2, f2, stats = clean_and_simplify(v, f, min_component_m=0.2, target_faces=2000)
    assert stats["faces"] <= 2000 and v2[:, 0].max() < 1.01
    assert np.abs(np.linalg.norm(v2, axis=1) - 1).max() < 0.03


def test_mesh_accuracy_figures():
    from capture4d.demo.room import _box

    rng = np.random.default_rng(0)
    v, f = _box((0, 0, 0), (1, 1, 1))
    pts = sample_surface(v, f, 5000, rng)
    same = mesh_accuracy(pts, (v, f), pts, (v, f))
    assert same["chamfer_m"] < 1e-6 and same["fscore_2cm"] == 1
    bigger = v * 1.06 - 0.03  # every face 3 cm further out
    shifted = mesh_accuracy(sample_surface(bigger, f, 5000, rng), (bigger, f), pts, (v, f))
    assert shifted["chamfer_m"] == pytest.approx(0.03, abs=0.005)
    assert shifted["fscore_5cm"] > 0.95 and shifted["fscore_2cm"] < 0.2
