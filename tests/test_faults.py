"""Fault injection: bad inputs and faults, each ending in one clear message (or a documented
recovery) and never in a silent wrong result or a half-written output.

Cases about the workflow run the real ``snakemake`` on a two-sequence copy of the tiny demo
capture (sequence ``good`` is already complete, ``broken`` gets the fault), up to the rule
concerned; cases about one reader are unit checks.
"""

import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from capture4d.body.model_file import load_body_model
from capture4d.body.standin import build_standin
from capture4d.config import check_config, typed_overrides, value_source
from capture4d.io import InputError, read_depth, read_image, read_json, read_npz, write_image, write_npz
from capture4d.scene.ply import read_mesh
from capture4d.sheet import read_markers, read_sequences
from capture4d.views.frames import iter_frames, read_meta
from capture4d.views.trajectory import check_coverage, read_samples
from conftest import ROOT, snakemake, tiny_config, write_config

HEADER = "scene\tsequence\tindoor\tv1_start\tv2_start\tfailed\tcontacts\tskills\n"


def _truncate(path: Path, keep: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def _intrinsics(tmp_path, **changes):
    data = {
        "K": [[500.0, 0, 319.5], [0, 500.0, 179.5], [0, 0, 1]],
        "width": 640,
        "height": 360,
        "fps": 30.0,
        "rotate_upright_cw": 90,
    }
    data.update(changes)
    (tmp_path / "intrinsics.json").write_text(json.dumps(data))
    return tmp_path


def _trajectory(path: Path, frames, rotation=None):
    samples = []
    for f in frames:
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_rotvec([0, 0, 0.01 * f]).as_matrix() if rotation is None else rotation(f)
        pose[:3, 3] = [0.01 * f, 0, 1.5]
        samples.append({"frame": f, "c2w": pose.tolist()})
    path.write_text(json.dumps({"frames": samples}))
    return path


# ---------------------------------------------------------------- readers (unit checks)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"fps": 0}, r"field 'fps'\): must be positive, got 0"),
        ({"K": [[0, 0, 0], [0, 0, 0], [0, 0, 0]]}, r"field 'K'\): focal lengths must be positive, got fx=0, fy=0"),
        ({"K": [[500.0, 0, 319.5], [0, 500.0, 179.5], [0, 0, 0]]}, r"field 'K'\): expected \[\[fx, s, cx\]"),
        (
            {"K": [[0, 0, 319.5], [0, 500.0, 179.5], [0, 0, 1]]},
            r"field 'K'\): focal lengths must be positive, got fx=0",
        ),
        (
            {"K": [[500.0, 0, 900.0], [0, 500.0, 179.5], [0, 0, 1]]},
            r"field 'K'\): principal point \(900, 179.5\) outside",
        ),
        ({"width": -640}, r"field 'width'\): must be positive"),
        ({"fps": "fast"}, r"field 'fps'\): expected a number, got 'fast'"),
        ({"K": None}, r"field 'K'\): not a numeric matrix|field 'K'\): expected a finite 3x3"),
    ],
)
def test_intrinsics_values_are_validated(tmp_path, changes, message):
    with pytest.raises(InputError, match=r"intrinsics\.json \(scene 's', sequence 'q', " + message):
        read_meta(_intrinsics(tmp_path, **changes), "s", "q")


def test_intrinsics_size_must_match_the_frames(tmp_path):
    from capture4d.views.recording import check_view_recording

    _intrinsics(tmp_path)
    _trajectory(tmp_path / "trajectory.json", range(3))
    for f in range(3):
        write_image(tmp_path / "images" / f"{f:06d}.jpg", np.zeros((180, 320, 3), np.uint8))
    with pytest.raises(
        InputError,
        match=r"000000\.jpg \(scene 's', sequence 'q'\): image is 320x180, "
        r"intrinsics\.json says 640x360",
    ):
        check_view_recording(tmp_path, "s", "q")


def test_missing_K_and_bad_json_name_file_and_field(tmp_path):
    data = json.loads(_intrinsics(tmp_path).joinpath("intrinsics.json").read_text())
    del data["K"]
    (tmp_path / "intrinsics.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match=r"intrinsics\.json \(scene 's', sequence 'q', field 'K'\): missing"):
        read_meta(tmp_path, "s", "q")
    (tmp_path / "intrinsics.json").write_text('{"K": [[1, 0')
    with pytest.raises(InputError, match=r"intrinsics\.json: not valid JSON"):
        read_meta(tmp_path, "s", "q")
    (tmp_path / "intrinsics.json").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError, match=r"intrinsics\.json: not valid JSON \(not UTF-8 text\)"):
        read_json(tmp_path / "intrinsics.json")


@pytest.mark.parametrize(
    "rotation, message",
    [
        (lambda f: np.diag([1.0, 1.0, -1.0]), r"not a rotation \(reflected: determinant -1\)"),
        (lambda f: 1.01 * np.eye(3), r"not a rotation \(scaled or sheared: determinant 1\.03"),
        (lambda f: np.arange(9.0).reshape(3, 3), r"not a rotation \(scaled or sheared"),
    ],
)
def test_rotations_that_are_not_rotations_are_refused(tmp_path, rotation, message):
    path = _trajectory(tmp_path / "trajectory.json", range(10), rotation=lambda f: rotation(f) if f == 3 else np.eye(3))
    with pytest.raises(
        InputError,
        match=r"trajectory\.json \(scene 's', sequence 'q', field 'frames\[3\]\.c2w'\) "
        r"\(frame 3\): " + message,
    ):
        read_samples(path, "s", "q")


@pytest.mark.parametrize(
    "frame, message",
    [
        (-1, r"field 'frames\[2\]\.frame'\): expected a frame number \(a whole number from 0\), got -1"),
        (2.5, r"got 2\.5"),
        (True, r"got True"),
        ("7", r"got '7'"),
    ],
)
def test_frame_numbers_must_be_whole_and_not_negative(tmp_path, frame, message):
    path = _trajectory(tmp_path / "trajectory.json", range(5))
    data = json.loads(path.read_text())
    data["frames"][2]["frame"] = frame
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=message):
        read_samples(path, "s", "q")


def test_nan_pose_and_repeated_frame(tmp_path):
    path = _trajectory(tmp_path / "trajectory.json", range(5))
    data = json.loads(path.read_text())
    data["frames"][1]["c2w"][0][3] = float("nan")
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=r"field 'frames\[1\]\.c2w'\): expected a finite 4x4 matrix"):
        read_samples(path, "s", "q")
    data["frames"][1] = dict(data["frames"][2])
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=r"frame 2 has two trajectory samples"):
        read_samples(path, "s", "q")


def test_trajectory_coverage_says_how_much_is_missing_and_where():
    check_coverage(np.r_[0:40, 45:100], 100, 0.9, 30, "t.json")  # a 5-frame gap: fine
    with pytest.raises(
        InputError,
        match=r"t\.json: the trajectory covers 50 of 491 frames \(10\.2 %; missing "
        r"frames 50-490\); .*the longest gap here 441",
    ):
        check_coverage(np.arange(50), 491, 0.9, 30, "t.json")
    with pytest.raises(InputError, match=r"covers 60 of 100 frames \(60\.0 %; missing frames 0-19, 80-99\)"):
        check_coverage(np.arange(20, 80), 100, 0.5, 15, "t.json")  # held ends count as gaps
    with pytest.raises(InputError, match=r"missing frames 10-49\).*longest gap here 40"):
        check_coverage(np.r_[0:10, 50:500], 500, 0.9, 30, "t.json")


def test_truncated_jpeg_png_and_depth_are_errors(tmp_path):
    image = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    write_image(tmp_path / "a.jpg", image)
    write_image(tmp_path / "a.png", image)
    write_image(tmp_path / "d.png", np.full((48, 64), 1500, np.uint16))
    assert read_image(tmp_path / "a.jpg", size=(64, 48)).shape == (48, 64, 3)
    assert read_depth(tmp_path / "d.png", 0.001)[0, 0] == pytest.approx(1.5)
    for name in ("a.jpg", "a.png", "d.png"):
        _truncate(tmp_path / name)
    with pytest.raises(InputError, match=r"a\.jpg \(scene 's', sequence 'q'\): corrupt or truncated image"):
        read_image(tmp_path / "a.jpg", "s", "q")
    with pytest.raises(InputError, match=r"a\.png: corrupt or truncated image"):
        read_image(tmp_path / "a.png")
    with pytest.raises(InputError, match=r"d\.png \(scene 's'\): corrupt or truncated depth image"):
        read_depth(tmp_path / "d.png", 0.001, "s")
    (tmp_path / "text.jpg").write_text("not an image")
    with pytest.raises(InputError, match=r"text\.jpg: not an image file"):
        read_image(tmp_path / "text.jpg")


def test_a_frame_of_another_size_is_refused_not_resized(tmp_path):
    for f, size in enumerate([(64, 48), (64, 48), (60, 48)]):
        write_image(tmp_path / "images" / f"{f:06d}.jpg", np.zeros((size[1], size[0], 3), np.uint8))
    frames = iter_frames(tmp_path, "s", "q", (64, 48))
    assert [n for n, _ in (next(frames), next(frames))] == [0, 1]
    with pytest.raises(InputError, match=r"000002\.jpg \(scene 's', sequence 'q'\): image is 60x48, expected 64x48"):
        next(frames)


def test_frames_are_numbered_by_name_not_position(tmp_path):
    for f in (0, 1, 2, 5, 6):
        write_image(tmp_path / "images" / f"{f:06d}.jpg", np.full((8, 8, 3), 10 * f, np.uint8))
    numbers = [n for n, _ in iter_frames(tmp_path, "s", "q")]
    assert numbers == [0, 1, 2, 5, 6]
    write_image(tmp_path / "images" / "frame.jpg", np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(InputError, match=r"frame\.jpg \(scene 's', sequence 'q'\): the file name holds no frame"):
        next(iter_frames(tmp_path, "s", "q"))
    (tmp_path / "images/frame.jpg").unlink()
    write_image(tmp_path / "images" / "5.png", np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(InputError, match=r"frame 5 is also"):
        next(iter_frames(tmp_path, "s", "q"))


def test_corrupt_npz_ply_and_model_files_name_the_file(tmp_path):
    write_npz(tmp_path / "a.npz", x=np.random.default_rng(0).random((200, 50)))
    _truncate(tmp_path / "a.npz")
    with pytest.raises(InputError, match=r"a\.npz: not a readable \.npz archive"):
        read_npz(tmp_path / "a.npz")
    np.save(tmp_path / "object.npy", np.array([{"x": 1}], dtype=object))
    shutil.copy(tmp_path / "object.npy", tmp_path / "object.npz")  # a pickled array: never loaded
    with pytest.raises(InputError, match=r"object\.npz: not a readable \.npz archive"):
        read_npz(tmp_path / "object.npz")
    np.savez(tmp_path / "model.npz", **build_standin())
    _truncate(tmp_path / "model.npz", 0.7)
    with pytest.raises(InputError, match=r"model\.npz: not a readable \.npz archive"):
        load_body_model(tmp_path / "model.npz")
    (tmp_path / "model.pkl").write_bytes(pickle.dumps(build_standin())[:5000])
    with pytest.raises(InputError, match=r"model\.pkl: not a body-model file"):
        load_body_model(tmp_path / "model.pkl")
    (tmp_path / "notes.pkl").write_text("SMPL model, see the website\n")  # text saved as a pickle
    with pytest.raises(InputError, match=r"notes\.pkl: not a body-model file"):
        load_body_model(tmp_path / "notes.pkl")
    import open3d as o3d

    o3d.io.write_triangle_mesh(str(tmp_path / "mesh.ply"), o3d.geometry.TriangleMesh.create_sphere())
    assert len(read_mesh(tmp_path / "mesh.ply")[1]) == 1520
    _truncate(tmp_path / "mesh.ply", 0.75)
    with pytest.raises(
        InputError,
        match=r"mesh\.ply: truncated or corrupt \(the header promises 762 vertices and "
        r"1520 faces",
    ):
        read_mesh(tmp_path / "mesh.ply")


def test_hostile_pickle_runs_nothing(tmp_path):
    target = tmp_path / "pwned"

    class Exploit:
        def __reduce__(self):
            return (os.system, (f"touch {target}",))

    (tmp_path / "evil.pkl").write_bytes(pickle.dumps({"v_template": Exploit()}))
    with pytest.raises(InputError, match=r"evil\.pkl: not a body-model file: refused to load posix\.system"):
        load_body_model(tmp_path / "evil.pkl")
    assert not target.exists()


def test_viewer_names_a_truncated_body_file(tmp_path):
    from capture4d.viewer import load_sequence

    write_npz(
        tmp_path / "body_aligned.npz",
        global_orient=np.zeros((5, 3)),
        body_pose=np.zeros((5, 23, 3)),
        betas=np.zeros(10),
        transl=np.zeros((5, 3)),
    )
    _truncate(tmp_path / "body_aligned.npz")
    with pytest.raises(InputError, match=r"body_aligned\.npz: not a readable \.npz archive"):
        load_sequence(tmp_path)


def test_sheet_bom_header_only_names_and_duplicates(tmp_path):
    row = "room\ttake1\ttrue\t1\t2\tfalse\t[]\t[]\n"
    sheet = tmp_path / "sequences.tsv"
    sheet.write_text("\ufeff" + HEADER + row, encoding="utf-8")
    assert read_sequences(sheet)[0]["scene"] == "room"
    sheet.write_text(HEADER)
    with pytest.raises(InputError, match=r"sequences\.tsv: the sheet has a header but no sequences"):
        read_sequences(sheet)
    for scene, sequence in (("..", "take1"), ("room", "."), ("room", "a/b"), (".hidden", "t")):
        sheet.write_text(HEADER + f"{scene}\t{sequence}\ttrue\t1\t2\tfalse\t[]\t[]\n")
        field = "scene" if scene != "room" else "sequence"
        with pytest.raises(InputError, match=rf"line 2 .*field '{field}': .* does not match"):
            read_sequences(sheet)
    sheet.write_text(HEADER + row + row)
    with pytest.raises(InputError, match=r"line 3 \(scene 'room', sequence 'take1'\): the sequence appears twice"):
        read_sequences(sheet)


def test_markers_are_checked(tmp_path):
    path = tmp_path / "markers.tsv"
    path.write_text("scene\tid\tx\ty\tz\nroom\t0\t1.0\tnorth\t0.0\n")
    with pytest.raises(InputError, match=r"markers\.tsv, line 2 \(scene 'room'\), field 'y': expected a number"):
        read_markers(path)


def test_nested_config_overrides_are_typed_and_named():
    config = tiny_config()
    overrides = typed_overrides(
        {"scene": {"tsdf": {"voxel_m": "0.02"}}, "demo": {"duration_s": "null", "enabled": "false"}, "data_root": "1"}
    )
    assert overrides == {
        "scene": {"tsdf": {"voxel_m": 0.02}},
        "demo": {"duration_s": None, "enabled": False},
        "data_root": "1",
    }  # a string field stays a string
    config["scene"]["tsdf"].update(overrides["scene"]["tsdf"])
    check_config(config)
    config["views"]["scale"] = 2.0
    with pytest.raises(InputError) as err:
        check_config(config)
    sources = [
        ("config.yaml", {"views": {"scale": 1.0}}),
        ("my.yaml", {"views": {"scale": 2.0}}),
        ("--config", {"scene": {"tsdf": {}}}),
    ]
    assert value_source(err.value.field, sources) == "my.yaml"


# ---------------------------------------------------------------- the workflow (real snakemake)


@pytest.fixture(scope="module")
def dataset(demo_run, tmp_path_factory):
    """A user's data set (demo off) from the tiny demo capture: scene 'room', sequences 'good' and
    'broken' (a copy of good, faults injected per test). Good's results are the demo's, complete."""
    root = tmp_path_factory.mktemp("faults")
    config = tiny_config()
    config["demo"]["enabled"] = False  # truth_root stays: the simulated detector needs the truth
    write_config(root, config)
    demo_data, demo_results = demo_run / "data/demo", demo_run / "results/demo"
    shutil.copytree(demo_run / "groundtruth/demo", root / "groundtruth/room", ignore=shutil.ignore_patterns("seq0"))
    shutil.copytree(demo_data / "scene", root / "data/room/scene")
    shutil.copytree(demo_results / "scene", root / "results/room/scene")
    shutil.copytree(demo_results / "sim", root / "results/room/sim")
    for sequence in ("good", "broken"):
        shutil.copytree(demo_data / "seq0", root / "data/room" / sequence)
        shutil.copytree(demo_run / "groundtruth/demo/seq0", root / "groundtruth/room" / sequence)
    shutil.copytree(demo_results / "seq0", root / "results/room/good")
    demo_sheet = demo_run / "data/sequences.tsv"
    lines = demo_sheet.read_text().splitlines()
    rows = [lines[1].replace("demo\tseq0", f"room\t{sequence}", 1) for sequence in ("good", "broken")]
    sheet = root / "data/sequences.tsv"
    sheet.write_text("\n".join([lines[0], *rows]) + "\n")
    stat = demo_sheet.stat()
    os.utime(sheet, (stat.st_atime, stat.st_mtime))  # as old as the results made from it
    plan = snakemake(root, "-n", "--rerun-triggers=mtime", "results/room/good/qc/qc.json")
    assert plan.returncode == 0 and "Nothing to be done" in plan.stdout + plan.stderr, plan.stdout[-3000:]
    return root


@pytest.fixture
def work(dataset, tmp_path):
    shutil.copytree(dataset, tmp_path, dirs_exist_ok=True, symlinks=True, ignore=shutil.ignore_patterns(".snakemake"))
    return tmp_path


def run(work, *args, timeout=900):
    result = snakemake(work, "--rerun-triggers=mtime", *args, timeout=timeout)
    return result, result.stdout + result.stderr


def targets(*names, sequences=("good", "broken")):
    return [f"results/room/{sequence}/{name}" for sequence in sequences for name in names]


def assert_no_partial_outputs(work):
    """Nothing half-written: no temporary file or staging folder of the atomic writers is left."""
    leftovers = [p for p in (work / "results").rglob(".*") if p.name != ".snakemake_timestamp"]
    assert not leftovers, leftovers


def assert_good_is_complete(work, dataset):
    """The other sequence's outputs are all there and the same as before the run."""
    for name in (
        "recording.json",
        "v1/view.json",
        "v2/trajectory.npz",
        "sync.json",
        "body_aligned.npz",
        "qc/qc.json",
        "sim/replay.json",
    ):
        path = work / "results/room/good" / name
        if name == "recording.json" and not (dataset / "results/room/good" / name).exists():
            continue
        assert path.is_file(), name
        assert path.read_bytes() == (dataset / "results/room/good" / name).read_bytes(), name


def log(work, name):
    return (work / "logs/room/broken" / name).read_text()


@pytest.mark.workflow
def test_deleted_frame_keeps_its_number_and_a_long_gap_is_refused(work, dataset):
    images = work / "data/room/broken/v1/images"
    (images / "000010.jpg").unlink()
    result, text = run(work, "--keep-going", *targets("v1/trajectory.npz"))
    assert result.returncode == 0, text[-3000:]
    broken, good = work / "results/room/broken/v1", work / "results/room/good/v1"
    view = json.loads((broken / "view.json").read_text())
    assert view["filled"] == {"10": 9} and view["frames"] == json.loads((good / "view.json").read_text())["frames"]
    for frame in (9, 11, 30):  # every later frame is still itself, with its own pose
        assert (broken / f"frames/{frame:06d}.jpg").read_bytes() == (good / f"frames/{frame:06d}.jpg").read_bytes()
    assert (broken / "frames/000010.jpg").read_bytes() == (broken / "frames/000009.jpg").read_bytes()
    np.testing.assert_allclose(np.load(broken / "trajectory.npz")["c2w"], np.load(good / "trajectory.npz")["c2w"])
    assert "1 missing frames filled with their nearest recorded neighbour: 10<-9" in log(work, "v1/view_frames.log")

    for frame in (11, 12, 13):
        (images / f"{frame:06d}.jpg").unlink()
    result, text = run(work, "--keep-going", *targets("v1/view.json"))
    assert result.returncode != 0
    assert "data/room/broken/v1 (scene 'room', sequence 'broken'): frames 10-13 are missing (4 of " in log(
        work, "v1/view_frames.log"
    )
    assert "views.max_gap_frames allows 2" in log(work, "v1/view_frames.log")
    assert not (work / "results/room/broken/v1/frames").exists()
    assert_no_partial_outputs(work)
    assert_good_is_complete(work, dataset)


@pytest.mark.workflow
def test_truncated_jpeg_stops_its_sequence(work, dataset):
    _truncate(work / "data/room/broken/v2/images/000005.jpg")
    result, text = run(work, "--keep-going", *targets("v2/view.json"))
    assert result.returncode != 0
    assert (
        "data/room/broken/v2/images/000005.jpg (scene 'room', sequence 'broken'): corrupt or truncated image "
        "(image file is truncated"
    ) in log(work, "v2/view_frames.log")
    assert "capture4d: data/room/broken/v2/images/000005.jpg" in text
    assert (
        not (work / "results/room/broken/v2/frames").exists()
        and not (work / "results/room/broken/v2/view.json").exists()
    )
    assert_no_partial_outputs(work)
    assert_good_is_complete(work, dataset)


@pytest.mark.workflow
def test_short_trajectory_is_refused_with_what_is_missing(work, dataset):
    path = work / "data/room/broken/v1/trajectory.json"
    data = json.loads(path.read_text())
    data["frames"] = data["frames"][:20]
    path.write_text(json.dumps(data))
    result, text = run(work, "--keep-going", *targets("v1/trajectory.npz"))
    assert result.returncode != 0
    frames = json.loads((work / "results/room/broken/v1/view.json").read_text())["frames"]
    message = log(work, "v1/view_trajectory.log")
    assert (
        f"data/room/broken/v1/trajectory.json (scene 'room', sequence 'broken'): the trajectory covers 20 of {frames}"
        in message
    )
    assert f"-{frames - 1})" in message and "views.min_trajectory_coverage is 0.8" in message
    assert not (work / "results/room/broken/v1/trajectory.npz").exists()
    assert_no_partial_outputs(work)
    assert_good_is_complete(work, dataset)


@pytest.mark.workflow
@pytest.mark.parametrize(
    "fault, file, message",
    [
        (
            "reflected",
            "v2/trajectory.json",
            "data/room/broken/v2/trajectory.json (scene 'room', sequence 'broken', field 'frames[3].c2w') (frame {frame}): "
            "not a rotation (reflected: determinant -1)",
        ),
        (
            "fps",
            "v1/intrinsics.json",
            "data/room/broken/v1/intrinsics.json (scene 'room', sequence 'broken', field 'fps'): must be positive, got 0",
        ),
        ("json", "v1/intrinsics.json", "data/room/broken/v1/intrinsics.json: not valid JSON"),
    ],
)
def test_bad_recording_file_fails_its_sequence_in_check_recording(work, dataset, fault, file, message):
    path = work / "data/room/broken" / file
    data = json.loads(path.read_text())
    if fault == "reflected":
        data["frames"][3]["c2w"] = (np.array(data["frames"][3]["c2w"]) @ np.diag([1.0, 1.0, -1.0, 1.0])).tolist()
        path.write_text(json.dumps(data))
        message = message.format(frame=data["frames"][3]["frame"])
    elif fault == "fps":
        path.write_text(json.dumps(dict(data, fps=0)))
    else:
        path.write_text(json.dumps(data)[:-20])
    result, text = run(work, "--keep-going", *targets("recording.json"))
    assert result.returncode != 0
    assert message in log(work, "check_recording.log")
    assert message.split(" (")[0] in (work / "logs/room/broken/check_recording.failed").read_text()
    assert not (work / "results/room/broken/recording.json").exists()
    assert_no_partial_outputs(work)
    assert_good_is_complete(work, dataset)


@pytest.mark.workflow
def test_keep_going_with_a_missing_file_runs_the_rest_and_lists_the_failure(work, dataset):
    """The issue's case 4: a missing input stops only its sequence; the statistics run over the rest."""
    (work / "data/room/broken/v2/trajectory.json").unlink()
    shutil.rmtree(work / "results/dataset", ignore_errors=True)
    result, text = run(work, "--keep-going", *targets("qc/qc.json"), "results/dataset/stats.json")
    assert result.returncode != 0
    assert "MissingInputException" not in text
    assert "data/room/broken/v2/trajectory.json: file not found" in log(work, "check_recording.log")
    stats = json.loads((work / "results/dataset/stats.json").read_text())
    assert stats["sequences"] == 1 and [s["sequence"] for s in stats["per_sequence"]] == ["good"]
    assert stats["failed"] == [
        {"scene": "room", "sequence": "broken", "reason": "missing data/room/broken/v2/trajectory.json"}
    ]
    table = (work / "results/dataset/sequences.tsv").read_text()
    assert "broken\tfailed" in table and "failed: missing data/room/broken/v2/trajectory.json" in table
    assert_no_partial_outputs(work)
    assert_good_is_complete(work, dataset)


@pytest.mark.workflow
def test_a_sequence_failing_at_run_time_is_listed_by_the_next_run(work, dataset):
    path = work / "data/room/broken/v1/trajectory.json"
    data = json.loads(path.read_text())
    c2w = np.array(data["frames"][2]["c2w"])
    c2w[:3, :3] *= 1.1  # a scaled rotation: refused, never orthonormalised silently
    data["frames"][2]["c2w"] = c2w.tolist()
    path.write_text(json.dumps(data))
    shutil.rmtree(work / "results/dataset", ignore_errors=True)
    wanted = (*targets("qc/qc.json"), "results/dataset/stats.json")
    first, _ = run(work, "--keep-going", *wanted)
    assert first.returncode != 0 and not (work / "results/dataset/stats.json").exists()
    second, _ = run(work, "--keep-going", *wanted)
    assert second.returncode != 0
    failed = json.loads((work / "results/dataset/stats.json").read_text())["failed"]
    assert [(f["scene"], f["sequence"]) for f in failed] == [("room", "broken")]
    assert failed[0]["reason"].startswith(
        "room/broken/check_recording: data/room/broken/v1/trajectory.json "
        "(scene 'room', sequence 'broken', field 'frames[2].c2w') "
        f"(frame {data['frames'][2]['frame']}): not a rotation (scaled"
    )
    assert_no_partial_outputs(work)
    assert_good_is_complete(work, dataset)


@pytest.mark.workflow
@pytest.mark.parametrize(
    "sheet, message",
    [
        ("..\ttake1", "field 'scene': '..' does not match"),
        ("room\t..", "field 'sequence': '..' does not match"),
        ("room\ta/b", "field 'sequence': 'a/b' does not match"),
        ("nowhere\ttake1", None),  # an unknown scene: its own failure, below
    ],
)
def test_names_that_leave_results_and_unknown_scenes(work, sheet, message):
    shutil.rmtree(work / "results")
    (work / "data/sequences.tsv").write_text(HEADER + sheet + "\ttrue\t1\t1\tfalse\t[]\t[]\n")
    if message:
        result, text = run(work, "-n")
        assert result.returncode != 0 and "data/sequences.tsv, line 2 (scene" in text and message in text
        assert not (work / "results").exists()
        return
    result, text = run(
        work, "--keep-going", "results/nowhere/scene/frames.json", "results/nowhere/take1/recording.json"
    )
    assert result.returncode != 0
    assert "MissingInputException" not in text
    assert (
        "data/nowhere/scene (scene 'nowhere'): no cameras.json or transforms.json"
        in (work / "logs/nowhere/scene_frames.log").read_text()
    )
    assert (
        "data/nowhere/take1/v1/intrinsics.json: file not found"
        in (work / "logs/nowhere/take1/check_recording.log").read_text()
    )
    assert not (work / "results/nowhere/scene/frames.json").exists()


@pytest.mark.workflow
@pytest.mark.parametrize(
    "case, message",
    [
        ("header only", "data/sequences.tsv: the sheet has a header but no sequences"),
        ("bom", None),
        ("bad markers", "data/markers.tsv, line 2 (scene 'room'), field 'x': expected a number, got 'left'"),
        (
            "bad cell",
            "data/sequences.tsv, line 3 (scene 'room', sequence 'broken'), field 'v1_start': expected a whole",
        ),
        ("duplicate", "data/sequences.tsv, line 3 (scene 'room', sequence 'good'): the sequence appears twice"),
    ],
)
def test_sheet_and_markers_are_checked_before_anything_runs(work, case, message):
    sheet = work / "data/sequences.tsv"
    lines = sheet.read_text().splitlines()
    if case == "header only":
        sheet.write_text(lines[0] + "\n")
    elif case == "bom":
        sheet.write_text("\ufeff" + sheet.read_text(), encoding="utf-8")
    elif case == "bad markers":
        (work / "data/markers.tsv").write_text("scene\tid\tx\ty\tz\nroom\t0\tleft\t0\t0\n")
    elif case == "bad cell":
        cells = lines[2].split("\t")
        cells[3] = "soon"
        sheet.write_text("\n".join([*lines[:2], "\t".join(cells)]) + "\n")
    else:
        sheet.write_text("\n".join([lines[0], lines[1], lines[1]]) + "\n")
    result, text = run(work, "-n", "results/room/good/recording.json")
    if message is None:
        assert result.returncode == 0, text[-2000:]
    else:
        assert result.returncode != 0 and message in text


@pytest.mark.workflow
def test_config_overrides_and_errors_name_their_source(work):
    result, text = run(work, "-n", "--config", "views={scale: 0.5, max_gap_frames: 0}", "--until", "view_frames")
    assert result.returncode == 0, text[-2000:]
    (work / "my.yaml").write_text("views:\n  scale: 2.0\n")
    result, text = run(work, "-n", "--configfile", str(work / "my.yaml"))
    assert result.returncode != 0
    assert (
        "my.yaml (config merged from config.yaml, my.yaml), field 'views.scale': 2.0 is greater than the "
        "maximum of 1" in text
    )
    result, text = run(work, "-n", "--config", "scene={tsdf: {voxel_m: fine}}")
    assert (
        result.returncode != 0
        and "--config (config merged from config.yaml, --config), field "
        "'scene.tsdf.voxel_m': 'fine' is not of type 'number'"
        in text
    )


@pytest.mark.workflow
def test_kill_then_unlock_and_rerun_incomplete_gives_the_same_outputs(work, dataset):
    shutil.rmtree(work / "results/room/good/v1")  # rebuilt and compared below
    command = [
        sys.executable,
        "-m",
        "snakemake",
        "--snakefile",
        str(ROOT / "Snakefile"),
        "--directory",
        str(work),
        "--cores",
        "1",
        "--rerun-triggers=mtime",
        "results/room/good/v1/view.json",
    ]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    folder, deadline = work / "results/room/good/v1", time.time() + 300
    while time.time() < deadline and not any(folder.glob(".frames.*/000005.jpg")):
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    assert not (folder / "view.json").exists() and not (folder / "frames").exists()  # nothing half-written in place
    dry, text = run(work, "-n", "results/room/good/v1/view.json")  # says the lock is there, and plans the redo
    assert dry.returncode == 0 and "Directory cannot be locked" in text and "view_frames" in text, text[-2000:]
    assert run(work, "--unlock")[0].returncode == 0
    result, text = run(work, "--rerun-incomplete", "results/room/good/v1/view.json")
    assert result.returncode == 0, text[-3000:]
    assert not list(folder.glob(".frames.*"))  # the killed job's staging folder went with the rerun
    for name in ("view.json", "frames/000000.jpg", "frames/000020.jpg"):
        assert (folder / name).read_bytes() == (dataset / "results/room/good/v1" / name).read_bytes(), name
    assert_no_partial_outputs(work)
