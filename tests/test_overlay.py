"""Overlay drawing lands where the camera projects, and the video is a browser-playable H.264 MP4."""

import re
import subprocess

import imageio_ffmpeg
import numpy as np
import pytest
import torch

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import load_body_model
from capture4d.geometry import look_at, project
from capture4d.qc.overlay import (
    draw_keypoints,
    draw_mesh,
    draw_overlay,
    draw_skeleton,
    output_size,
    scale_intrinsics,
    scale_points,
    side_by_side,
    write_overlay_video,
)
from capture4d.settings import OverlayVideo, defaults

OVERLAY = defaults(OverlayVideo)

K = np.array([[200.0, 0.0, 79.5], [0.0, 200.0, 59.5], [0.0, 0.0, 1.0]])
C2W = look_at(np.array([0.0, -3.0, 1.0]), np.array([0.0, 0.0, 1.0]))  # looks along +y at z = 1


def _black():
    return np.zeros((120, 160, 3), np.uint8)


def _pixel(point):
    """Row and column of a world point's pixel."""
    pixels, _ = project(np.asarray(point, float)[None], K, C2W)
    u, v = np.round(pixels[0]).astype(int)
    return v, u


def test_skeleton_is_drawn_at_the_projected_joints():
    joints = np.array([[0.0, 0.0, 1.0], [0.4, 0.0, 1.2], [-0.4, 0.0, 0.6]])
    image = _black()
    draw_skeleton(image, joints, K, C2W, parents=(-1, 0, 0), names=("pelvis", "left_hip", "right_hip"))
    for joint in joints:
        assert image[_pixel(joint)].any()
    middle = (joints[0] + joints[1]) / 2  # on the bone
    assert image[_pixel(middle)].any()
    assert not image[5, 150].any()  # far from every bone
    assert tuple(image[_pixel(joints[1])]) != tuple(image[_pixel(joints[2])])  # left and right differ


def test_mesh_fills_faces_towards_the_camera_only():
    square = np.array([[-0.5, 0.0, 0.5], [0.5, 0.0, 0.5], [0.5, 0.0, 1.5], [-0.5, 0.0, 1.5]])
    towards = np.array([[0, 1, 2], [0, 2, 3]])  # counter-clockwise seen from the camera at -y
    image = np.full((120, 160, 3), 100, np.uint8)
    draw_mesh(image, square, towards, K, C2W, alpha=0.5, rgb=(255, 255, 255))
    centre = image[_pixel([0.0, 0.0, 1.0])]
    assert (centre > 100).all() and (centre < 255).all()  # blended, not opaque
    assert (image[2, 2] == 100).all()
    image = np.full((120, 160, 3), 100, np.uint8)
    draw_mesh(image, square, towards[:, ::-1], K, C2W)  # the same faces turned away: culled
    assert (image == 100).all()


def test_keypoints_are_coloured_by_confidence():
    image = _black()
    draw_keypoints(image, np.array([[40.0, 30.0, 1.0], [120.0, 90.0, 0.0], [100.0, 30.0, 0.2]]))
    red, green, _ = image[30, 40]
    assert green > 200 and red < 50
    assert not image[90, 120].any()  # confidence 0: not drawn
    red, green, _ = image[30, 100]
    assert red > green


def test_standin_body_lands_on_its_projection():
    model = BodyModel(load_body_model("standin"), dtype=torch.float64)
    orient = torch.tensor([[np.pi / 2, 0.0, 0.0]], dtype=torch.float64)  # canonical Y up -> world Z up
    with torch.no_grad():
        out = model(
            orient,
            torch.zeros(1, 23, 3, dtype=torch.float64),
            torch.zeros(10, dtype=torch.float64),
            torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64),
        )
    vertices, joints = out["vertices"][0].numpy(), out["joints"][0].numpy()
    image = np.full((120, 160, 3), 50, np.uint8)
    draw_overlay(image, K, C2W, vertices, model.faces.numpy(), joints, np.zeros((17, 3)), "v1 frame 0")
    chest = (joints[3] + joints[6]) / 2
    assert (image[_pixel(chest)] != 50).any()
    assert (image[-3, 3] == 50).all() and (image[-3, -3] == 50).all()  # the body is nowhere near
    assert (image[:4, :4] == 0).all()  # the label's box


def test_scaling_keeps_projections_consistent():
    assert output_size(360, 640, 320) == (180, 320)
    assert output_size(360, 640, 720) == (360, 640)
    point = np.array([[0.3, 0.5, 1.4]])
    pixels, _ = project(point, K, C2W)
    new_size = output_size(160, 120, 45)
    scaled, _ = project(point, scale_intrinsics(K, (160, 120), new_size), C2W)
    np.testing.assert_allclose(scale_points(pixels, (160, 120), new_size), scaled, atol=1e-9)


def test_side_by_side_matches_heights_and_pads_to_even():
    row = side_by_side([np.ones((25, 33, 3), np.uint8), np.ones((50, 40, 3), np.uint8)])
    assert row.shape == (26, 54, 3)  # 25 rows padded to 26; 33 + 20 = 53 columns padded to 54
    assert row[-1].max() == 0 and row[:, -1].max() == 0


def _probe(path):
    result = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True
    )
    return next(line for line in result.stderr.splitlines() if "Video:" in line)


def test_video_is_h264_yuv420p_side_by_side(tmp_path):
    path = tmp_path / "overlay.mp4"
    rng = np.random.default_rng(0)
    frames = [
        [rng.integers(0, 255, (41, 33, 3), np.uint8), rng.integers(0, 255, (41, 30, 3), np.uint8)] for _ in range(7)
    ]
    assert write_overlay_video(path, iter(frames), 15, OVERLAY.crf, OVERLAY.preset) == 7
    stream = _probe(path)
    assert "h264" in stream and "yuv420p" in stream and re.search(r"\b64x42\b", stream) and "15 fps" in stream
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    assert meta["size"] == (64, 42)
    assert sum(1 for _ in reader) == 7
    data = path.read_bytes()
    assert data.index(b"moov") < data.index(b"mdat")  # +faststart: playable while it downloads
    assert [p.name for p in tmp_path.iterdir()] == ["overlay.mp4"]  # no temporary left


def test_no_frames_is_an_error_and_writes_nothing(tmp_path):
    with pytest.raises(ValueError, match="no frames"):
        write_overlay_video(tmp_path / "overlay.mp4", iter([]), 30, OVERLAY.crf, OVERLAY.preset)
    assert not any(tmp_path.iterdir())
