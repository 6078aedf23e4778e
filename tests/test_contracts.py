"""capture4d.contracts: the files stages hand each other, checked on write and on read."""

import numpy as np
import pytest

from capture4d.contracts import Cameras, HeightMap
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
