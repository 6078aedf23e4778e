"""A SpectacularAI recording folder read as a phone view: its VIO trajectory per frame.

The SpectacularAI recorder writes a phone's folder as ``data.jsonl`` (gyroscope and
accelerometer samples and one line per frame, sorted by time, seconds), ``calibration.json``
(camera intrinsics and ``imuToCamera``), the video ``data.mov``/``data.mp4``/``data.mkv``,
and optionally ``vio_config.yaml`` and ``metadata.json``. :func:`ingest` checks them, replays
the recording through the SDK's visual-inertial odometry (CPU) and returns what the canonical
layout holds: ``intrinsics.json`` and ``trajectory.json`` (one pose per tracked frame:
camera-to-world, OpenCV axes, the SDK's gravity-aligned, Z-up, metric world) with the SDK's
tracking status per frame. Frames that the VIO did not track are left out: they are the
trajectory's gaps, filled and reported by ``view_trajectory``.

The SDK (``spectacularAI`` on PyPI) is free for non-commercial use only; it is an optional
dependency, imported only here. It decodes the video with the system's ``ffmpeg`` and
``ffprobe`` (Debian's ``ffmpeg`` package).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

from ..io import InputError, describe, read_json

LOG = "data.jsonl"
CALIBRATION = "calibration.json"
VIDEOS = ("data.mov", "data.mp4", "data.mkv")
MODELS = ("pinhole", "brown-conrady", "kannala-brandt4")
STATUS = {0: "INIT", 1: "TRACKING", 2: "LOST_TRACKING"}
NO_OUTPUT = -1  # the VIO gave no pose for the frame
# Columns: the upright camera's y axis (image down) in sensor camera coordinates, per clockwise turn.
_UPRIGHT_DOWN = {0: (0.0, 1.0), 90: (1.0, 0.0), 180: (0.0, -1.0), 270: (-1.0, 0.0)}


def is_recording(folder: str | Path) -> bool:
    return (Path(folder) / LOG).is_file()


def find_video(folder: str | Path, scene: str, sequence: str) -> Path:
    folder = Path(folder)
    for name in VIDEOS:
        if (folder / name).is_file():
            return folder / name
    raise InputError(
        f"{describe(folder, scene, sequence)}: a SpectacularAI recording ({LOG}) without its video "
        f"({', '.join(VIDEOS)})"
    )


@dataclass
class Calibration:
    K: np.ndarray  # 3x3, pixel centres at integers (OpenCV)
    width: int
    height: int
    model: str
    imu_to_camera: np.ndarray  # 4x4, p_cam = T p_imu


def read_calibration(path: str | Path, scene: str, sequence: str) -> Calibration:
    """The primary camera of ``calibration.json``; distorted models are refused (frames are used as stored)."""
    data = read_json(path)
    cameras = data.get("cameras") if isinstance(data, dict) else None
    if not isinstance(cameras, list) or not cameras or not isinstance(cameras[0], dict):
        raise InputError(f"{describe(path, scene, sequence, 'cameras')}: expected a list of camera objects")
    camera = cameras[0]
    for key in (
        "focalLengthX",
        "focalLengthY",
        "principalPointX",
        "principalPointY",
        "imageWidth",
        "imageHeight",
        "model",
        "imuToCamera",
    ):
        if key not in camera:
            raise InputError(f"{describe(path, scene, sequence, f'cameras[0].{key}')}: missing")
    try:
        fx, fy, cx, cy = (
            float(camera[k]) for k in ("focalLengthX", "focalLengthY", "principalPointX", "principalPointY")
        )
        width, height = int(camera["imageWidth"]), int(camera["imageHeight"])
        imu_to_camera = np.asarray(camera["imuToCamera"], float)
        distortion = np.asarray(camera.get("distortionCoefficients") or [], float)
    except (TypeError, ValueError) as err:
        raise InputError(f"{describe(path, scene, sequence, 'cameras[0]')}: not a number ({err})") from None
    if camera["model"] not in MODELS:
        raise InputError(
            f"{describe(path, scene, sequence, 'cameras[0].model')}: expected one of {MODELS}, got {camera['model']!r}"
        )
    if camera["model"] != "pinhole" and np.any(distortion != 0):
        raise InputError(
            f"{describe(path, scene, sequence, 'cameras[0].distortionCoefficients')}: the "
            f"{camera['model']} frames are distorted; only undistorted (pinhole) recordings are read"
        )
    rotation = imu_to_camera[:3, :3] if imu_to_camera.shape == (4, 4) else None
    if (
        rotation is None
        or not np.all(np.isfinite(imu_to_camera))
        or not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-4)
        or not np.allclose(imu_to_camera[3], [0, 0, 0, 1])
    ):
        raise InputError(f"{describe(path, scene, sequence, 'cameras[0].imuToCamera')}: expected a rigid 4x4 transform")
    if min(fx, fy, width, height) <= 0:
        raise InputError(
            f"{describe(path, scene, sequence, 'cameras[0]')}: focal lengths and image size must be positive"
        )
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    return Calibration(K, width, height, camera["model"], imu_to_camera)


def read_log(path: str | Path, scene: str, sequence: str) -> tuple[np.ndarray, dict]:
    """The primary camera's frame times (N,), frame ``number`` i at index i, and counts of the IMU lines."""
    numbers, times, counts = [], [], {"gyroscope": 0, "accelerometer": 0}
    try:
        lines = Path(path).read_text().splitlines()
    except FileNotFoundError:
        raise InputError(f"{describe(path, scene, sequence)}: file not found") from None
    for i, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        where = f"{path}, line {i} (scene {scene!r}, sequence {sequence!r})"
        try:
            entry = json.loads(line)
            if "sensor" in entry:
                kind = entry["sensor"]["type"]
                if kind in counts:
                    counts[kind] += 1
            elif "frames" in entry:
                if any(frame.get("cameraInd", 0) == 0 for frame in entry["frames"]):
                    numbers.append(int(entry["number"]))
                    times.append(float(entry["time"]))
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
            raise InputError(f"{where}: not a sensor or frame line ({type(err).__name__}: {err})") from None
    if not numbers:
        raise InputError(f"{describe(path, scene, sequence)}: no frame lines")
    missing = [kind for kind, count in counts.items() if count == 0]
    if missing:
        raise InputError(
            f"{describe(path, scene, sequence)}: no {' and no '.join(missing)} lines; the IMU is "
            f"required (without it the VIO tracks no frame)"
        )
    numbers, times = np.array(numbers), np.array(times)
    if not np.array_equal(numbers, np.arange(len(numbers))):
        first = int(np.flatnonzero(numbers != np.arange(len(numbers)))[0])
        raise InputError(
            f"{describe(path, scene, sequence, 'number')}: frame numbers must run 0, 1, 2, ...; "
            f"frame line {first} has number {numbers[first]}"
        )
    if np.any(np.diff(times) <= 0):
        first = int(np.flatnonzero(np.diff(times) <= 0)[0]) + 1
        raise InputError(
            f"{describe(path, scene, sequence, 'time')}: frame times must increase; frame {first} "
            f"is not later than frame {first - 1}"
        )
    return times, counts


def count_video_frames(video: Path, scene: str, sequence: str) -> int:
    """Frames in the video's first stream, by ffprobe (the tool the SDK itself runs)."""
    for tool in ("ffprobe", "ffmpeg"):
        if shutil.which(tool) is None:
            raise InputError(
                f"{describe(video, scene, sequence)}: the SpectacularAI SDK decodes the video with "
                f"{tool}, which is not installed (Debian: apt-get install ffmpeg)"
            )
    result = subprocess.run(
        [
            "ffprobe",
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-count_packets",
            "-show_entries",
            "stream=nb_read_packets",
            "-of",
            "csv=p=0",
            str(video),
        ],
        capture_output=True,
        text=True,
    )
    try:
        return int(result.stdout.strip().splitlines()[0].strip(","))
    except (IndexError, ValueError):
        raise InputError(
            f"{describe(video, scene, sequence)}: ffprobe cannot read the video ({result.stderr.strip()[-300:]})"
        ) from None


def device_configuration(folder: Path) -> dict:
    """The SDK's parameter set for the recording's device, as its own ``sai-cli`` picks it
    (``metadata.json`` platform ios, or a preset named in ``vio_config.yaml``); none otherwise."""
    from spectacularAI.cli.process.process import parse_input_dir

    preset, _ = parse_input_dir(str(folder))
    return {"parameterSets": ["wrapper-base", preset]} if preset else {}


def run_vio(folder: Path) -> list[tuple[float, int, np.ndarray]]:
    """(time, tracking status, camera-to-world of the primary camera) per VIO output."""
    try:
        import spectacularAI
    except ImportError:
        raise InputError(
            f"{folder}: reading a SpectacularAI recording needs the SpectacularAI SDK (non-commercial "
            f"terms), not installed: `./run --spectacularai ...` or `uv sync --group spectacularai`"
        ) from None
    outputs = []

    def on_output(output):
        camera = output.getCameraPose(0)
        outputs.append((float(camera.pose.time), int(output.status), np.asarray(camera.getCameraToWorldMatrix())))

    replay = spectacularAI.Replay(str(folder), configuration=device_configuration(folder))
    replay.setPlaybackSpeed(-1)  # as fast as the CPU goes
    replay.setOutputCallback(on_output)
    replay.runReplay()
    replay.close()
    return outputs


def per_frame(frame_times: np.ndarray, outputs: list[tuple[float, int, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Each frame's pose (N, 4, 4) and status (N,) from the outputs at its time (NO_OUTPUT where none)."""
    c2w = np.tile(np.eye(4), (len(frame_times), 1, 1))
    status = np.full(len(frame_times), NO_OUTPUT)
    tolerance = 0.25 * float(np.median(np.diff(frame_times))) if len(frame_times) > 1 else 1e-3
    for t, state, pose in outputs:
        i = int(np.clip(np.searchsorted(frame_times, t), 1, len(frame_times) - 1)) if len(frame_times) > 1 else 0
        if len(frame_times) > 1 and abs(frame_times[i - 1] - t) < abs(frame_times[i] - t):
            i -= 1
        if abs(frame_times[i] - t) <= tolerance:
            c2w[i], status[i] = pose, state
    return c2w, status


def upright_rotation(c2w: np.ndarray) -> int:
    """How far to turn a stored frame clockwise to make it upright: the turn that brings the
    gravity direction (median over frames, in the sensor image) closest to the image's down."""
    down = np.median(np.einsum("nji,j->ni", c2w[:, :3, :3], np.array([0.0, 0.0, -1.0]))[:, :2], axis=0)
    return max(_UPRIGHT_DOWN, key=lambda turn: float(np.dot(_UPRIGHT_DOWN[turn], down)))


def _spans(mask: np.ndarray) -> list[list[int]]:
    """[first, last] frame of each run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return [[int(a), int(b) - 1] for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1))]


def ingest(folder: str | Path, scene: str, sequence: str, min_tracked_ratio: float) -> dict:
    """Check a recording, run the SDK's VIO on it and return the canonical view files' contents:
    ``intrinsics`` and ``trajectory`` (for the JSON files), the ``video`` path and a ``report``."""
    folder = Path(folder)
    calibration = read_calibration(folder / CALIBRATION, scene, sequence)
    frame_times, imu_counts = read_log(folder / LOG, scene, sequence)
    video = find_video(folder, scene, sequence)
    video_frames = count_video_frames(video, scene, sequence)
    if video_frames < len(frame_times):
        raise InputError(
            f"{describe(video, scene, sequence)}: {video_frames} frames, but {folder / LOG} has "
            f"{len(frame_times)} frame lines"
        )
    start = time.perf_counter()
    outputs = run_vio(folder)
    seconds = time.perf_counter() - start
    c2w, status = per_frame(frame_times, outputs)
    tracked = status == 1
    n = len(frame_times)
    if tracked.sum() < max(2, min_tracked_ratio * n):
        raise InputError(
            f"{describe(folder, scene, sequence)}: the SpectacularAI VIO tracked {int(tracked.sum())} "
            f"of {n} frames, fewer than {min_tracked_ratio:.0%} (spectacularai.min_tracked_ratio)"
        )
    rotation = upright_rotation(c2w[tracked])
    gaps = _spans(~tracked)
    report = {
        "sdk": f"spectacularAI {metadata.version('spectacularai')}",
        "vio_seconds": round(seconds, 2),
        "video": str(video),
        "video_frames": video_frames,
        "frames": n,
        "imu_lines": imu_counts,
        "tracked": int(tracked.sum()),
        "tracked_ratio": float(tracked.mean()),
        "status": {name: int((status == value).sum()) for value, name in {**STATUS, NO_OUTPUT: "NO_OUTPUT"}.items()},
        "gaps": gaps,
        "longest_gap": max((b - a + 1 for a, b in gaps), default=0),
        "rotate_upright_cw": rotation,
        "camera_model": calibration.model,
    }
    intrinsics = {
        "K": calibration.K,
        "width": calibration.width,
        "height": calibration.height,
        "fps": 1.0 / float(np.median(np.diff(frame_times))),
        "rotate_upright_cw": rotation,
        "source": f"SpectacularAI recording {folder}",
    }
    trajectory = canonical_trajectory(frame_times, c2w, status)
    return {"intrinsics": intrinsics, "trajectory": trajectory, "video": video, "report": report}


def canonical_trajectory(frame_times: np.ndarray, c2w: np.ndarray, status: np.ndarray) -> dict:
    """trajectory.json's contents: the VIO's pose of each tracked frame, and the frames it did not track."""
    tracked = status == 1
    return {
        "world": "SpectacularAI VIO (metric, gravity-aligned Z up, own origin and yaw)",
        "frames": [
            {"frame": i, "timestamp": float(frame_times[i]), "c2w": c2w[i], "status": STATUS[int(status[i])]}
            for i in np.flatnonzero(tracked)
        ],
        "untracked": [
            {"frame": int(i), "timestamp": float(frame_times[i]), "status": STATUS.get(int(status[i]), "NO_OUTPUT")}
            for i in np.flatnonzero(~tracked)
        ],
    }
