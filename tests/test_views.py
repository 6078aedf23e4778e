import json

import numpy as np
import pytest

from capture4d.geometry import look_at, project
from capture4d.io import InputError
from capture4d.views.frames import ViewMeta, read_meta, sensor_to_upright, upright, upright_intrinsics
from capture4d.views.trajectory import fill, read_samples


@pytest.mark.parametrize("rotation", [0, 90, 180, 270])
def test_upright_frame_intrinsics_and_pose_agree(rotation):
    """A world point lands on the same content in the sensor frame and in the turned frame."""
    K = np.array([[460.0, 0, 319.5], [0, 455.0, 179.5], [0, 0, 1]])
    meta = ViewMeta(K, 640, 360, 30.0, rotation)
    c2w = look_at(np.array([0.0, 0.0, 1.5]), np.array([3.0, 0.5, 1.2]))
    point = np.array([[3.0, 0.8, 1.6]])
    ((u, v),) = project(point, K, c2w)[0]
    image = np.zeros((360, 640), np.uint8)
    image[int(round(v)), int(round(u))] = 255
    K_up, w, h = upright_intrinsics(meta, 1.0)
    turned = upright(image, rotation, (w, h))
    ((u2, v2),) = project(point, K_up, c2w @ sensor_to_upright(rotation))[0]
    row, col = np.unravel_index(np.argmax(turned), turned.shape)
    assert (col, row) == (int(round(u2)), int(round(v2)))
    if rotation in (90, 270):
        assert (w, h) == (360, 640)


def test_scaled_intrinsics_keep_pixel_centres():
    meta = ViewMeta(np.array([[400.0, 0, 319.5], [0, 400.0, 179.5], [0, 0, 1]]), 640, 360, 30.0, 0)
    K, w, h = upright_intrinsics(meta, 0.5)
    assert (w, h) == (320, 180)
    np.testing.assert_allclose(K[:2, 2], [159.5, 89.5])
    assert K[0, 0] == 200.0


def test_bad_rotation_names_file_and_field(tmp_path):
    (tmp_path / "intrinsics.json").write_text(
        json.dumps({"K": np.eye(3).tolist(), "width": 4, "height": 4, "fps": 30, "rotate_upright_cw": 45})
    )
    with pytest.raises(InputError, match=r"sequence 'q', field 'rotate_upright_cw'\): must be 0, 90, 180 or 270"):
        read_meta(tmp_path, "s", "q")


def test_trajectory_gaps_are_interpolated_and_reported(tmp_path):
    from scipy.spatial.transform import Rotation

    frames = [0, 1, 2, 6, 7]
    poses = []
    for f in frames:
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_rotvec([0, 0, 0.1 * f]).as_matrix()
        pose[:3, 3] = [0.5 * f, 0, 1]
        poses.append({"frame": f, "c2w": pose.tolist()})
    path = tmp_path / "trajectory.json"
    path.write_text(json.dumps({"frames": poses}))
    got_frames, got = read_samples(path, "s", "q")
    filled, report = fill(got_frames, got, 10)
    np.testing.assert_allclose(filled[4, :3, 3], [2.0, 0, 1])
    assert Rotation.from_matrix(filled[4, :3, :3]).as_rotvec()[2] == pytest.approx(0.4)
    np.testing.assert_allclose(filled[9], filled[7])  # held after the last sample
    assert report == {
        "frames": 10,
        "samples": 5,
        "filled": 5,
        "held_at_ends": 2,
        "longest_gap": 3,
        "gaps": [[3, 5], [8, 9]],
        "samples_after_last_frame": 0,
    }


def test_frames_come_from_a_video_when_there_is_no_image_folder(tmp_path):
    import cv2

    from capture4d.views.frames import iter_frames

    writer = cv2.VideoWriter(str(tmp_path / "video.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 30, (64, 48))
    for f in range(12):
        frame = np.zeros((48, 64, 3), np.uint8)
        frame[:, : 4 * f + 4] = 200
        writer.write(frame)
    writer.release()
    numbers, frames = zip(*iter_frames(tmp_path, "s", "q", (64, 48)))
    assert numbers == tuple(range(12))  # numbered by their timestamps
    assert frames[0].shape == (48, 64, 3) and frames[5][:, :20].mean() > 150 > frames[5][:, 30:].mean()


def test_a_view_without_frames_is_an_input_error(tmp_path):
    from capture4d.views.frames import iter_frames

    with pytest.raises(InputError, match=r"\(scene 's', sequence 'q'\): no images/ folder and no video"):
        next(iter_frames(tmp_path, "s", "q"))
