"""Write a phone's recording as the SpectacularAI recorder does: video, IMU and calibration.

A recording folder holds ``data.mp4`` (the frames as the sensor saw them), ``data.jsonl``
(gyroscope and accelerometer samples and one line per frame, sorted by time, seconds) and
``calibration.json`` (the camera's intrinsics and the IMU-to-camera transform). The IMU is
synthesised from the camera's true trajectory: its poses per frame are interpolated by
splines (a cubic for the position, SciPy's rotation spline for the orientation), which pass
through every frame's pose, so the frames and the IMU describe the same motion; then the
noise and bias of a phone-grade MEMS IMU are added. The SDK's VIO tracks such a recording,
so its trajectory drifts as a phone's own does.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Iterable

import imageio_ffmpeg
import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from ..geometry import rigid
from ..io import atomic_path, write_json

IMU_RATE_HZ = 200.0
GRAVITY = 9.81
# A phone's IMU axes as seen from its main camera (OpenCV axes), as on Android phones held
# in landscape: IMU x along the camera's -y, IMU y along -x, z backwards; 1 cm beside it.
IMU_TO_CAMERA = rigid(np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]), np.array([0.01, 0.0, 0.0]))


@dataclass
class ImuNoise:
    """A phone-grade MEMS IMU: white noise of the order of the BMI160's data sheet (gyroscope
    0.007 deg/s/sqrt(Hz), accelerometer 180 ug/sqrt(Hz)), turn-on biases that a factory
    calibration leaves, and a slow random walk of both biases."""

    gyro_density: float = 2e-4  # rad/s/sqrt(Hz), white noise
    accel_density: float = 2e-3  # m/s^2/sqrt(Hz)
    gyro_bias: float = 5e-3  # rad/s, turn-on bias (standard deviation per axis, 0.3 deg/s)
    accel_bias: float = 5e-2  # m/s^2 (5 mg)
    gyro_walk: float = 2e-5  # rad/s^2/sqrt(Hz), bias random walk
    accel_walk: float = 3e-4  # m/s^3/sqrt(Hz)


def imu_samples(
    times: np.ndarray,
    c2w: np.ndarray,
    imu_to_camera: np.ndarray,
    noise: ImuNoise,
    rng: np.random.Generator,
    rate_hz: float = IMU_RATE_HZ,
):
    """IMU times (M,), gyroscope (M, 3) in rad/s and accelerometer (M, 3) specific force in m/s^2.

    ``c2w`` (N, 4, 4) are the camera's poses at ``times`` (N,) in a Z-up world; the IMU's
    own pose is ``c2w @ imu_to_camera``. The samples cover [times[0], times[-1]].
    """
    imu = c2w @ imu_to_camera
    position = CubicSpline(times, imu[:, :3, 3], bc_type="natural")
    orientation = RotationSpline(times, Rotation.from_matrix(imu[:, :3, :3]))
    t = np.arange(times[0], times[-1], 1.0 / rate_hz)
    h = 1e-4  # the body rate from the spline's orientation just before and after each sample
    before, after = orientation(np.maximum(t - h, times[0])), orientation(np.minimum(t + h, times[-1]))
    span = np.minimum(t + h, times[-1]) - np.maximum(t - h, times[0])
    gyro = (before.inv() * after).as_rotvec() / span[:, None]
    rotation = orientation(t).as_matrix()
    accel = np.einsum("nji,nj->ni", rotation, position(t, 2) + np.array([0.0, 0.0, GRAVITY]))
    dt = 1.0 / rate_hz
    for values, density, bias, walk in (
        (gyro, noise.gyro_density, noise.gyro_bias, noise.gyro_walk),
        (accel, noise.accel_density, noise.accel_bias, noise.accel_walk),
    ):
        drift = bias * rng.normal(size=3) + np.cumsum(walk * np.sqrt(dt) * rng.normal(size=values.shape), 0)
        values += drift + density / np.sqrt(dt) * rng.normal(size=values.shape)
    return t, gyro, accel


def write_recording(
    out_dir: str | Path,
    frames: Iterable[np.ndarray],
    times: np.ndarray,
    c2w: np.ndarray,
    K: np.ndarray,
    width: int,
    height: int,
    rng: np.random.Generator,
    noise: ImuNoise = ImuNoise(),
) -> None:
    """Write ``data.mp4``, ``data.jsonl`` and ``calibration.json`` for frames (RGB, sensor-oriented)
    taken at ``times`` by a camera at ``c2w`` (OpenCV axes, Z-up world)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fps = 1.0 / float(np.median(np.diff(times)))
    count = _write_video(out_dir / "data.mp4", frames, width, height, fps)
    if count != len(times):
        raise ValueError(f"{out_dir}: {count} frames for {len(times)} frame times")
    _write_log(out_dir / "data.jsonl", times, *imu_samples(times, c2w, IMU_TO_CAMERA, noise, rng))
    write_json(
        out_dir / "calibration.json",
        {
            "cameras": [
                {
                    "focalLengthX": K[0, 0],
                    "focalLengthY": K[1, 1],
                    "principalPointX": K[0, 2],
                    "principalPointY": K[1, 2],
                    "imageWidth": width,
                    "imageHeight": height,
                    "model": "pinhole",
                    "imuToCamera": IMU_TO_CAMERA,
                }
            ]
        },
    )


def _write_video(path: Path, frames: Iterable[np.ndarray], width: int, height: int, fps: float) -> int:
    """The frames as an H.264 video (near-lossless, as a recorder keeps them); how many there were."""
    with atomic_path(path) as tmp:
        writer = imageio_ffmpeg.write_frames(
            str(tmp),
            (width, height),
            fps=fps,
            codec="libx264",
            macro_block_size=1,
            quality=None,
            output_params=["-crf", "16"],
        )
        writer.send(None)
        count = 0
        for count, frame in enumerate(frames, start=1):  # noqa: B007 (the count is read after the loop)
            writer.send(np.ascontiguousarray(frame))
        writer.close()
    return count


def _write_log(path: Path, times: np.ndarray, t: np.ndarray, gyro: np.ndarray, accel: np.ndarray) -> None:
    """``data.jsonl``: the IMU samples (at ``t``) and one line per frame (at ``times``), sorted by time."""
    lines = [
        (float(ti), 0, {"sensor": {"type": "gyroscope", "values": g.tolist()}, "time": float(ti)})
        for ti, g in zip(t, gyro)
    ]
    lines += [
        (float(ti), 1, {"sensor": {"type": "accelerometer", "values": a.tolist()}, "time": float(ti)})
        for ti, a in zip(t, accel)
    ]
    lines += [
        (float(ti), 2, {"frames": [{"cameraInd": 0, "time": float(ti)}], "number": i, "time": float(ti)})
        for i, ti in enumerate(times)
    ]
    lines.sort(key=lambda line: line[:2])
    with atomic_path(path) as tmp:
        tmp.write_text("".join(json.dumps(line[2]) + "\n" for line in lines))
