"""capture4d.contracts: the files stages hand each other, checked on write and on read."""

import numpy as np
import pytest

from capture4d.contracts import Body, Cameras, HeightMap, Keypoints2D, Keypoints3D
from capture4d.io import InputError, read_npz, write_npz


def _grid(**change):
    x, y = np.float32(0.05) * np.arange(4, dtype=np.float32), 1 + np.float32(0.05) * np.arange(3, dtype=np.float32)
    height = np.full((3, 4), 0.4, np.float32)
    height[0, 0] = np.nan
    arrays = {"height": height, "x": x, "y": y, "cell_m": np.float32(0.05), "floor_z": np.float32(-0.01)}
    return arrays | change


def test_a_height_map_reads_back_as_written(tmp_path):
    HeightMap(**_grid()).save(tmp_path / "heightmap.npz")
    loaded = HeightMap.load(tmp_path / "heightmap.npz").as_dict()
    stored = read_npz(tmp_path / "heightmap.npz")
    assert loaded.keys() == stored.keys() == _grid().keys()
    for key, value in _grid().items():
        np.testing.assert_array_equal(loaded[key], value)
        assert loaded[key].dtype == stored[key].dtype == np.float32


@pytest.mark.parametrize(
    "change, message",
    [
        (
            {"height": np.zeros((4, 3), np.float32)},
            "field 'height': expected float (len(y), len(x)) = (3, 4), got float32 of shape (4, 3)",
        ),
        ({"height": np.full((3, 4), np.nan, np.float32)}, "field 'height': no cell has a surface"),
        ({"x": np.float32([0, 0.1, 0.2, 0.3])}, "field 'x': cell centres are not 0.05 m apart"),
        ({"cell_m": np.float32(0)}, "field 'cell_m': must be positive, got 0.0"),
        ({"floor_z": np.array([0.0, 1.0])}, "field 'floor_z': expected a finite number, got float64 of shape (2,)"),
    ],
)
def test_a_bad_height_map_is_one_line_naming_the_field(tmp_path, change, message):
    path = tmp_path / "heightmap.npz"
    write_npz(path, **_grid(**change))
    with pytest.raises(InputError) as err:
        HeightMap.load(path)
    assert str(err.value) == f"{path}, {message}"
    with pytest.raises(ValueError, match="field"):
        HeightMap(**_grid(**change)).save(tmp_path / "never.npz")
    assert not (tmp_path / "never.npz").exists()


def test_a_height_map_without_its_arrays_is_refused(tmp_path):
    write_npz(tmp_path / "heightmap.npz", height=np.zeros((3, 4), np.float32))
    with pytest.raises(InputError, match=r"missing arrays \['x', 'y', 'cell_m', 'floor_z'\]"):
        HeightMap.load(tmp_path / "heightmap.npz")


def _cameras(**change):
    c2w = np.tile(np.eye(4), (5, 1, 1))
    c2w[:, :3, 3] = np.arange(15).reshape(5, 3)
    arrays = {
        "frame_ids": np.arange(5),
        "view_frame_ids": 7 + np.arange(5),
        "c2w": c2w,
        "K": np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]),
        "width": np.int64(640),
        "height": np.int64(480),
        "registered_frames": np.array([7, 9]),
    }
    return arrays | change


def test_cameras_read_back_as_written(tmp_path):
    Cameras(**_cameras()).save(tmp_path / "cameras.npz")
    loaded = Cameras.load(tmp_path / "cameras.npz")
    for key, value in _cameras().items():
        np.testing.assert_array_equal(getattr(loaded, key), value)
    assert loaded.as_dict().keys() == read_npz(tmp_path / "cameras.npz").keys()


def _reflected():
    c2w = _cameras()["c2w"].copy()
    c2w[2, 0, 0] = -1
    return c2w


@pytest.mark.parametrize(
    "change, message",
    [
        (
            {"c2w": np.zeros((5, 3, 4))},
            "field 'c2w': expected finite (T, 4, 4) camera-to-world matrices, got float64 of shape (5, 3, 4)",
        ),
        ({"c2w": _reflected()}, "field 'c2w': not rigid (a rotation and a translation)"),
        ({"frame_ids": np.arange(4)}, "field 'frame_ids': expected (5,) integers, got int64 of shape (4,)"),
        (
            {"K": np.diag([-500.0, 500, 1])},
            "field 'K': expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with positive "
            "focal lengths, got [[-500.0, 0.0, 0.0], [0.0, 500.0, 0.0], [0.0, 0.0, 1.0]]",
        ),
        ({"width": np.float64(640.5)}, "field 'width': expected a positive whole number of pixels, got array(640.5)"),
    ],
)
def test_bad_cameras_are_one_line_naming_the_field(tmp_path, change, message):
    path = tmp_path / "cameras.npz"
    write_npz(path, **_cameras(**change))
    with pytest.raises(InputError) as err:
        Cameras.load(path)
    assert str(err.value) == f"{path}, {message}"
    with pytest.raises(ValueError, match="Cameras for .*never.npz, field"):
        Cameras(**_cameras(**change)).save(tmp_path / "never.npz")
    assert not (tmp_path / "never.npz").exists()


def _body(frames=4, **change):
    rng = np.random.default_rng(0)
    joints = rng.uniform(-0.8, 0.8, (frames, 24, 3))
    arrays = {
        "global_orient": rng.normal(0, 0.3, (frames, 3)),
        "body_pose": rng.normal(0, 0.1, (frames, 23, 3)),
        "betas": np.zeros(10),
        "transl": rng.normal(0, 1, (frames, 3)),
        "joints": joints,
        "keypoints": joints[:, :23],
        "feet": joints[:, :4],
        "frame_ids": np.arange(frames),
        "contact": np.zeros((frames, 4), bool),
    }
    return arrays | change


def _keypoints2d(frames=4, **change):
    keypoints = np.full((frames, 23, 3), 0.8)
    keypoints[..., :2] = 100.0
    keypoints[0, 3] = 0  # not found
    arrays = {
        "frame_ids": np.arange(frames),
        "view_frame_ids": np.arange(frames),
        "keypoints": keypoints,
        "boxes": np.tile([10.0, 20.0, 300.0, 400.0], (frames, 1)),
        "backend": np.array("simulated"),
        "note": np.array("true keypoints projected with noise"),
    }
    return arrays | change


def _keypoints3d(frames=4, **change):
    rng = np.random.default_rng(1)
    joints = rng.uniform(-0.8, 0.8, (frames, 23, 3))
    valid = np.ones((frames, 23), bool)
    joints[0, 20], valid[0, 20] = np.nan, False
    arrays = {
        "frame_ids": np.arange(frames),
        "joints": joints,
        "valid": valid,
        "confidence": np.where(valid, 0.7, 0.0),
        "residual_px": np.full((2, frames, 23), 1.5),
        "swapped": np.zeros((2, frames), bool),
        "joints_dlt": joints,
        "status": np.where(valid, 0, 3),
        "status_names": np.array(["two_views", "one_view_in_time", "filled_in_time", "not_detected"]),
        "status_counts": np.array([frames * 23 - 1, 0, 0, 1]),
        "keypoints2d": np.full((2, frames, 23, 3), 0.5),
    }
    return arrays | change


@pytest.mark.parametrize(
    "contract, arrays",
    [(Body, _body), (Body, lambda: {k: v for k, v in _body().items() if k != "contact"}), (Keypoints2D, _keypoints2d)]
    + [(Keypoints2D, lambda: _keypoints2d(masks=np.zeros((4, 6, 5), bool))), (Keypoints3D, _keypoints3d)],
)
def test_bodies_and_keypoints_read_back_as_written(tmp_path, contract, arrays):
    contract(**arrays()).save(tmp_path / "file.npz")
    loaded = contract.load(tmp_path / "file.npz")
    stored = read_npz(tmp_path / "file.npz")
    assert loaded.as_dict().keys() == stored.keys() == arrays().keys()
    for key, value in arrays().items():
        np.testing.assert_array_equal(getattr(loaded, key), value)
        assert stored[key].dtype == np.asarray(value).dtype


@pytest.mark.parametrize(
    "contract, arrays, message",
    [
        (Body, _body(body_pose=np.zeros((4, 69))), "field 'body_pose': expected finite axis-angles (rad) (4, 23, 3), "),
        (Body, _body(betas=np.zeros(16)), "field 'betas': expected finite shape coefficients (10,), got float64"),
        (Body, _body(transl=np.full((4, 3), np.inf)), "field 'transl': expected finite translations (m) (4, 3), "),
        (Body, _body(contact=np.zeros((4, 4))), "field 'contact': expected booleans (4, 4), got float64 of shape"),
        (Body, _body(joints=1000 * _body()["joints"]), "field 'joints': the median frame's points spread over "),
        (Body, _body(frame_ids=np.arange(4.0)), "field 'frame_ids': expected frame numbers (n,), got float64"),
        (Keypoints2D, _keypoints2d(keypoints=np.zeros((4, 17, 3))), "field 'keypoints': expected finite x, y (px), "),
        (Keypoints2D, _keypoints2d(keypoints=np.zeros((4, 23))), "field 'keypoints': expected finite x, y (px), "),
        (Keypoints2D, _keypoints2d(boxes=np.zeros((3, 4))), "field 'boxes': expected finite person boxes (px) (4, 4)"),
        (Keypoints2D, _keypoints2d(backend=np.array(3)), "field 'backend': expected a name (), got int64 of shape ()"),
        (
            Keypoints2D,
            _keypoints2d(keypoints=np.full((4, 23, 3), 80.0)),
            "field 'keypoints': confidences (the third value) must lie in [0, 1]",
        ),
        (Keypoints2D, _keypoints2d(masks=np.zeros((4, 6, 5))), "field 'masks': expected person masks (4, n, n), "),
        (Keypoints3D, _keypoints3d(valid=np.ones((4, 23), bool)), "field 'joints': a valid joint is not finite"),
        (Keypoints3D, _keypoints3d(swapped=np.zeros((3, 4), bool)), "field 'swapped': expected booleans (2, 4), "),
        (Keypoints3D, _keypoints3d(status_counts=np.zeros(3, int)), "field 'status_counts': expected counts (4,), "),
        (
            Keypoints3D,
            _keypoints3d(joints=10 * np.nan_to_num(_keypoints3d()["joints"])),
            "field 'joints': the median frame's points spread over ",
        ),
    ],
)
def test_a_bad_body_or_keypoints_file_is_one_line_naming_the_field(tmp_path, contract, arrays, message):
    path = tmp_path / "file.npz"
    write_npz(path, **arrays)
    with pytest.raises(InputError) as err:
        contract.load(path)
    assert str(err.value).startswith(f"{path}, {message}")
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match=f"{contract.__name__} for .*never.npz, field"):
        contract(**arrays).save(tmp_path / "never.npz")
    assert not (tmp_path / "never.npz").exists()


def test_keypoints_cut_to_the_synchronised_interval(tmp_path):
    keypoints = Keypoints2D(**_keypoints2d(frames=6))
    keypoints.keypoints[:, :, 0] = np.arange(6)[:, None]
    cut = keypoints.synchronised("kp.npz", {"start": {"v1": 2}, "frames": 3}, "v1")
    np.testing.assert_array_equal(cut[:, 0, 0], [2, 3, 4])
    with pytest.raises(
        InputError, match=r"kp.npz, field 'keypoints': 6 frames of v1, the synchronised interval needs frames 2 to 6"
    ):
        keypoints.synchronised("kp.npz", {"start": {"v1": 2}, "frames": 5}, "v1")
