"""SpectacularAI recordings: the synthesised recorder output, its checks, and the view ingest
through the real ``snakemake`` command with the real SDK's VIO."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from spectacular_walk import write_walk
import yaml

from capture4d.demo.sequence import SENSOR_SIZE, UPRIGHT_TO_SENSOR, sensor_K
from capture4d.demo.spectacular import GRAVITY, ImuNoise, imu_samples, write_recording
from capture4d.geometry import look_at, rigid, rot_z
from capture4d.io import InputError
from capture4d.sheet import write_sequences
from capture4d.geometry import fit_yaw_translation
from capture4d.views.spectacular import device_configuration, ingest, upright_rotation

ROOT = Path(__file__).resolve().parents[1]
NO_NOISE = ImuNoise(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def tiny_recording(folder: Path, n: int = 8, size=(64, 48)) -> None:
    """A few flat grey frames with IMU lines: enough for the checks that run before the VIO."""
    times = 10.0 + np.arange(n) / 30.0
    c2w = np.array([rigid(np.eye(3), [0.01 * i, 0.0, 1.0]) for i in range(n)])
    frames = (np.full((size[1], size[0], 3), 100 + i, np.uint8) for i in range(n))
    write_recording(folder, frames, times, c2w, sensor_K(), *size, np.random.default_rng(0))


def test_imu_at_rest_and_turning_reads_gravity_and_the_rate():
    times = np.arange(31) / 30.0
    c2w = np.array(
        [rigid(rot_z(0.5 * t) @ look_at(np.zeros(3), [1.0, 0.0, 0.0])[:3, :3], [1.0, 2.0, 1.5]) for t in times]
    )  # turning about the vertical at 0.5 rad/s, in place
    t, gyro, accel = imu_samples(times, c2w, np.eye(4), NO_NOISE, np.random.default_rng(0))
    assert t[0] == times[0] and t[-1] < times[-1] and np.allclose(np.diff(t), 1 / 200)
    inner = (t > 0.1) & (t < 0.9)
    # The camera's vertical is its -y axis: a turn about world +z is a turn about camera -y.
    assert np.allclose(gyro[inner], [0.0, -0.5, 0.0], atol=1e-3)
    assert np.allclose(accel[inner], [0.0, -GRAVITY, 0.0], atol=1e-3)  # specific force: up, along camera -y


def test_upright_rotation_follows_gravity():
    upright = look_at(np.zeros(3), [1.0, 0.0, 0.0])
    assert upright_rotation(upright[None]) == 0
    assert upright_rotation((upright @ UPRIGHT_TO_SENSOR)[None]) == 90


def test_an_iphone_recording_selects_the_sdks_ios_preset(tmp_path):
    # As the SDK's own sai-cli: metadata.json's platform picks the parameter set; none, the defaults.
    assert device_configuration(tmp_path) == {}
    (tmp_path / "metadata.json").write_text(json.dumps({"platform": "ios"}))
    preset = device_configuration(tmp_path)["parameterSets"]
    assert preset[0] == "wrapper-base" and preset[1].startswith("ios")


def test_missing_or_malformed_calibration_names_the_file(tmp_path):
    tiny_recording(tmp_path)
    calibration = tmp_path / "calibration.json"
    good = json.loads(calibration.read_text())
    for broken, field in (
        ("{not json", "not valid JSON"),
        (json.dumps({"cams": []}), "cameras"),
        (json.dumps({"cameras": [{k: v for k, v in good["cameras"][0].items() if k != "model"}]}), "cameras[0].model"),
        (json.dumps({"cameras": [{**good["cameras"][0], "imuToCamera": [[1, 0], [0, 1]]}]}), "cameras[0].imuToCamera"),
    ):
        calibration.write_text(broken)
        with pytest.raises(InputError, match=r"calibration\.json.*" + field.replace("[", r"\[").replace(".", r"\.")):
            ingest(tmp_path, "s", "q", 0.5)
    calibration.unlink()
    with pytest.raises(InputError, match=r"calibration\.json: file not found"):
        ingest(tmp_path, "s", "q", 0.5)


def test_a_recording_without_imu_lines_is_refused(tmp_path):
    tiny_recording(tmp_path)
    log = tmp_path / "data.jsonl"
    log.write_text("".join(line + "\n" for line in log.read_text().splitlines() if '"gyroscope"' not in line))
    with pytest.raises(InputError, match=r"data\.jsonl.*no gyroscope lines; the IMU is required"):
        ingest(tmp_path, "s", "q", 0.5)


def test_a_video_shorter_than_its_frame_lines_is_refused(tmp_path):
    tiny_recording(tmp_path / "long", n=8)
    tiny_recording(tmp_path / "short", n=5)
    shutil.copy(tmp_path / "short/data.mp4", tmp_path / "long/data.mp4")
    with pytest.raises(InputError, match=r"data\.mp4.*5 frames, but .*data\.jsonl has 8 frame lines"):
        ingest(tmp_path / "long", "s", "q", 0.5)


@pytest.mark.workflow
def test_recording_through_snakemake_is_tracked_and_accurate(tmp_path):
    n = 150
    phone = tmp_path / "data/room/take1/v1"
    _, truth = write_walk(phone, n)
    shutil.copytree(phone, phone.parent / "v2")  # a sequence has two phones; check_recording reads both
    w, h = SENSOR_SIZE
    recorded = sorted((p.name, p.stat().st_mtime_ns) for p in phone.iterdir())
    write_sequences(
        tmp_path / "data/sequences.tsv",
        [
            {
                "scene": "room",
                "sequence": "take1",
                "indoor": True,
                "v1_start": 0,
                "v2_start": 0,
                "failed": False,
                "contacts": "[]",
                "skills": "[]",
            }
        ],
    )
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    config["demo"]["enabled"] = False
    config.update(data_root="data", sequences="data/sequences.tsv", markers="data/markers.tsv", truth_root="")
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config))
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "snakemake",
            "--snakefile",
            str(ROOT / "Snakefile"),
            "--directory",
            str(tmp_path),
            "--cores",
            "2",
            "results/room/take1/v1/trajectory.npz",
        ],
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert result.returncode == 0, result.stderr[-5000:]
    assert sorted((p.name, p.stat().st_mtime_ns) for p in phone.iterdir()) == recorded  # the input is untouched

    out = tmp_path / "results/room/take1/v1"
    report = json.loads((out / "ingest.json").read_text())
    assert report["frames"] == n and report["tracked_ratio"] >= 0.95, report
    assert report["rotate_upright_cw"] == 90 and report["status"]["LOST_TRACKING"] == 0
    # Frames and timestamps one to one: every frame decoded, every pose at its data.jsonl time.
    assert len(list((out / "frames").glob("*.jpg"))) == n
    view = json.loads((out / "view.json").read_text())
    assert view["frames"] == n and (view["width"], view["height"]) == (h, w)
    frame_times = {
        entry["number"]: entry["time"] for entry in map(json.loads, (phone / "data.jsonl").open()) if "frames" in entry
    }
    samples = json.loads((out / "recording/trajectory.json").read_text())["frames"]
    assert len(samples) == report["tracked"]
    assert all(s["timestamp"] == frame_times[s["frame"]] and s["status"] == "TRACKING" for s in samples)
    poses = np.load(out / "trajectory.npz")
    assert np.array_equal(poses["frame_ids"], np.arange(n)) and poses["sampled"].sum() == report["tracked"]

    # The VIO trajectory against the truth after the registration's yaw + translation fit (no scale).
    frame = np.array([s["frame"] for s in samples])
    vio = np.array([s["c2w"] for s in samples])
    scale, yaw, shift = fit_yaw_translation(vio[:, :3, 3], truth[frame, :3, 3], vio[:, :3, :3], truth[frame, :3, :3])
    error = np.linalg.norm(vio[:, :3, 3] @ rot_z(yaw).T + shift - truth[frame, :3, 3], axis=1)
    assert scale == 1.0 and np.median(error) <= 0.02, (np.median(error), error.max())
    # Gravity-aligned, OpenCV camera axes: the rotations agree once the yaw is applied.
    cos = (np.trace(rot_z(yaw) @ vio[:, :3, :3] @ np.swapaxes(truth[frame, :3, :3], 1, 2), axis1=1, axis2=2) - 1) / 2
    assert np.degrees(np.median(np.arccos(np.clip(cos, -1, 1)))) < 1.0


def test_imported_keypoints_of_a_recording_take_the_ingested_intrinsics(tmp_path):
    # A phone folder with a SpectacularAI recording and a detector's OpenPose files: the import
    # reads the keypoints there and the intrinsics view_ingest writes (the folder has none).
    for view in ("v1", "v2"):
        phone = tmp_path / "data/room/take1" / view
        tiny_recording(phone)
        (phone / "pose").mkdir()
        (phone / "pose/take1_000000000000_keypoints.json").write_text(json.dumps({"people": []}))
    write_sequences(
        tmp_path / "data/sequences.tsv",
        [
            {
                "scene": "room",
                "sequence": "take1",
                "indoor": True,
                "v1_start": 0,
                "v2_start": 0,
                "failed": False,
                "contacts": "[]",
                "skills": "[]",
            }
        ],
    )
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    config["demo"]["enabled"] = False
    config["keypoints"] = {"backend": "import"}
    config.update(data_root="data", sequences="data/sequences.tsv", markers="data/markers.tsv", truth_root="")
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config))
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "snakemake",
            "--snakefile",
            str(ROOT / "Snakefile"),
            "--directory",
            str(tmp_path),
            "--cores",
            "1",
            "-n",
            "results/room/take1/v1/keypoints.npz",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-5000:]
    job = result.stdout.split("rule keypoints_2d:")[1].split("rule ")[0]
    inputs = job.split("input:")[1].split("\n")[0]
    assert "results/room/take1/v1/recording/intrinsics.json" in inputs
    assert "data/room/take1/v1/pose/take1_000000000000_keypoints.json" in inputs
