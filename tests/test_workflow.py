"""The real ``snakemake`` command on a tiny generated capture."""

import json
import re
import shutil

import numpy as np
import pytest

from capture4d.contracts import Body
from conftest import snakemake, tiny_config, write_config

pytestmark = pytest.mark.workflow


def test_demo_and_scene_branch_outputs(demo_run):
    scene = demo_run / "results/demo/scene"
    for name in (
        "frames.json",
        "mesh_raw.ply",
        "mesh.ply",
        "heightmap.npz",
        "colmap.json",
        "database.db",
        "eval.json",
        "sparse/cameras.bin",
        "sparse/images.bin",
        "sparse/points3D.bin",
    ):
        assert (scene / name).is_file(), name
    evaluation = json.loads((scene / "eval.json").read_text())
    assert evaluation["fscore_5cm"] > 0.9
    assert evaluation["chamfer_m"] < 0.02
    assert evaluation["colmap_mean_reproj_px"] < 1.0
    assert evaluation["colmap_registered"] >= 12 and evaluation["colmap_points"] > 200
    grid = np.load(scene / "heightmap.npz")
    assert grid["height"].shape == (len(grid["y"]), len(grid["x"])) and abs(float(grid["floor_z"])) < 0.05
    for rule in ("demo_capture", "demo/scene_colmap", "demo/scene_tsdf", "demo/scene_mesh", "demo/scene_eval"):
        assert (demo_run / "benchmarks" / f"{rule}.tsv").is_file()
        assert (demo_run / "logs" / f"{rule}.log").is_file()
    # COLMAP's own log (glog, through pycolmap) reaches the rule's log: every scan image extracted, then the
    # points triangulated at the known poses, then the package's summary.
    log = (demo_run / "logs/demo/scene_colmap.log").read_text()
    frames = json.loads((scene / "frames.json").read_text())["frames"]
    assert f"Processed file [{len(frames)}/{len(frames)}]" in log
    assert "triangulation" in log and "INFO capture4d: scene demo: {" in log


def test_human_branch_outputs_and_accuracy(demo_run):
    sequence = demo_run / "results/demo/seq0"
    for name in ("sync.json", "sync.png", "cameras.json", "keypoints3d.npz", "body.npz", "fit.json", "eval.json"):
        assert (sequence / name).is_file(), name
    for view in ("v1", "v2"):
        for name in (
            "view.json",
            "trajectory.npz",
            "trajectory.json",
            "keypoints.npz",
            "registration.npz",
            "registration.json",
            "cameras.npz",
        ):
            assert (sequence / view / name).is_file(), f"{view}/{name}"
        keypoints = np.load(sequence / view / "keypoints.npz")
        assert str(keypoints["backend"]) == "simulated"
        frames = json.loads((sequence / view / "view.json").read_text())["frames"]  # every raw frame
        assert keypoints["view_frame_ids"].tolist() == list(range(frames))
        assert np.load(sequence / view / "registration.npz")["c2w"].shape == (frames, 4, 4)
        registration = json.loads((sequence / view / "registration.json").read_text())
        assert registration["registered_ratio"] >= 0.5
    refinement = json.loads((sequence / "cameras.json").read_text())
    assert refinement["scene_reprojection_px_after"] <= refinement["scene_reprojection_px_before"] + 1e-6
    assert "human_two_view_px_after" in refinement
    sync = json.loads((sequence / "sync.json").read_text())
    body = Body.load(sequence / "body.npz")
    assert body.body_pose.shape == (sync["frames"], 23, 3) and body.betas.shape == (10,)
    # The fit's losses are its report (not strings in body.npz), and QC shows them.
    report = json.loads((sequence / "fit.json").read_text())
    assert list(report["stages"]) == list(report["iterations"]) and set(report["stages"]["stage_b"]) == {"start", "end"}
    assert report["stages"]["stage_b"]["end"] <= report["stages"]["stage_b"]["start"]
    assert json.loads((sequence / "qc/qc.json").read_text())["fit"]["terms"] == report["terms"]
    evaluation = json.loads((sequence / "eval.json").read_text())
    assert evaluation["sync_offset_err_frames"] <= 1
    # 0.5 s of motion is too little for the keypoints' offset (bench/sync.py measures it on the
    # whole demo); here: both estimates and their agreement are written.
    assert {"keypoints", "cue_offset", "agreement_frames", "estimates_agree", "confidence"} <= set(sync)
    assert sync["agreement_frames"] == pytest.approx(sync["cue_offset"] - sync["keypoints"]["offset"])
    assert evaluation["cam_center_err_m"] < 0.05 and evaluation["cam_rot_err_deg"] < 2.0
    assert evaluation["kp3d_mpjpe_mm"] < 60 and evaluation["wa_mpjpe_mm"] < 80
    # The simulated detector's 3 px noise, measured against the truth as a real detector's would be.
    assert evaluation["keypoints_2d"]["v1"]["backend"] == "simulated"
    assert evaluation["kp2d_detection_rate"] == 1.0 and 2.0 < evaluation["kp2d_median_px"] < 6.0


def test_markers_contact_alignment_and_simulator_export(demo_run):
    import mujoco

    scene = json.loads((demo_run / "results/demo/scene/eval.json").read_text())
    assert scene["markers_missed"] == [] and scene["markers_spurious"] == []
    assert max(scene["marker_error_m"].values()) < 0.02
    sequence = demo_run / "results/demo/seq0"
    alignment = json.loads((sequence / "contact.json").read_text())
    # cut short, the performance never reaches marker 1
    assert alignment["annotated"] == [{"frame": 0, "marker": 0, "point": None, "foot": "both"}]
    assert alignment["status"] in ("within_tolerance", "aligned", "scan_disagrees")
    assert alignment["residual_after_m"] < 0.01 and alignment["projection_change_px"] < 1e-6
    assert alignment["scan_px_before"] < 1.0  # the registered cameras meet the scan
    for view in ("v1", "v2"):
        moved = not np.array_equal(
            np.load(sequence / view / "cameras_aligned.npz")["c2w"], np.load(sequence / view / "cameras.npz")["c2w"]
        )
        assert moved == (alignment["status"] == "aligned")
    sim = sequence / "sim"
    humanoid = mujoco.MjModel.from_xml_path(str(sim / "humanoid.xml"))
    assert (humanoid.nq, humanoid.nu) == (76, 69)
    frames = json.loads((sequence / "sync.json").read_text())["frames"]
    assert np.load(sim / "qpos.npz")["qpos"].shape == (frames, 76)
    assert np.load(sim / "motion_amass.npz")["poses"].shape == (frames, 72)
    plan = json.loads((sim / "plan.json").read_text())
    assert [s["skill"] for s in plan["segments"]] == ["follow"]
    colliders = mujoco.MjModel.from_xml_path(str(demo_run / "results/demo/sim/scene.xml"))
    assert 0 < colliders.ngeom <= json.loads((demo_run / "results/demo/sim/colliders.json").read_text())["hulls"]
    replay = json.loads((sim / "replay.json").read_text())
    assert replay["tracking_self"]["min"] == pytest.approx(1.0)
    assert replay["tracking_perturbed"]["max"] < 1.0
    assert replay["penetration_m"]["median"] < 0.05
    assert (demo_run / "results/demo/sim/scene.urdf").is_file() and (demo_run / "results/demo/sim/scene.obj").is_file()


def test_qc_overlay_dataset_stats_and_the_report(demo_run):
    qc = demo_run / "results/demo/seq0/qc"
    for name in (
        "qc.json",
        "overview.html",
        "registration.png",
        "keypoints.png",
        "fit_losses.png",
        "feet.png",
        "top_view.png",
        "sync.png",
        "overlay.mp4",
    ):
        assert (qc / name).is_file(), name
    checks = json.loads((qc / "qc.json").read_text())
    assert checks and "status" in json.dumps(checks)
    stats = json.loads((demo_run / "results/dataset/stats.json").read_text())
    assert stats["sequences"] == 1 and stats["failed"] == []
    assert (demo_run / "results/dataset/figure3.png").is_file()
    report = demo_run / "report.html"
    result = snakemake(demo_run, "--report", str(report))
    assert result.returncode == 0, result.stderr[-3000:]
    text = report.read_text()
    for caption in ("good:", "Figure 3", "Sequence demo/seq0", "overlay.mp4"):
        assert caption.lower() in text.lower(), caption


def test_unannotated_sync_stops_with_the_proposal(demo_run, tmp_path):
    import shutil

    shutil.copytree(demo_run, tmp_path, dirs_exist_ok=True, ignore=shutil.ignore_patterns(".snakemake"))
    sheet = tmp_path / "data/sequences.tsv"
    lines = sheet.read_text().splitlines()
    header, row = lines[0].split("\t"), lines[1].split("\t")
    row[header.index("v2_start")] = ""
    sheet.write_text("\n".join([lines[0], "\t".join(row)]) + "\n")
    (tmp_path / "logs/demo/seq0/sync_evidence.png").unlink()
    result = snakemake(tmp_path, "--forcerun", "sync_views", "--until", "sync_views")
    assert result.returncode != 0
    log = (tmp_path / "logs/demo/seq0/sync_views.log").read_text()
    assert re.search(
        r"field 'v2_start'\): not annotated yet; the cue vanishes at v1 37, v2 22 \(v2 - v1 = -15\); "
        r"the keypoints agree best at v2 - v1 = [-+]\d+\.\d\d \(confidence \d\.\d\d\) "
        r"\(evidence: logs/demo/seq0/sync_evidence.png\)",
        log,
    )
    assert (tmp_path / "logs/demo/seq0/sync_evidence.png").stat().st_size > 0  # kept by the failed job
    assert not (tmp_path / "results/demo/seq0/sync.json").exists()


def test_sparse_model_is_colmap_binary_in_the_scan_world(demo_run):
    import pycolmap

    model = pycolmap.Reconstruction(str(demo_run / "results/demo/scene/sparse"))
    truth = json.loads((demo_run / "groundtruth/demo/scene.json").read_text())
    assert model.num_images() == 24
    xyz = np.array([p.xyz for p in model.points3D.values()])
    lo, hi = np.array([-0.2, -0.2, -0.2]), np.array(truth["size"]) + 0.2
    assert np.mean(np.all((xyz > lo) & (xyz < hi), axis=1)) > 0.95  # metric, Z-up room coordinates


def test_demo_capture_layout_and_sheet(demo_run):
    from capture4d.sheet import read_markers, read_sequences

    data = demo_run / "data"
    row = read_sequences(data / "sequences.tsv")[0]
    truth = json.loads((demo_run / "groundtruth/demo/seq0/sync.json").read_text())
    assert (row["v1_start"], row["v2_start"]) == (truth["v1_start"], truth["v2_start"])
    assert row["v1_start"] != row["v2_start"]
    assert not (data / "markers.tsv").exists(), "the demo's markers are found in the scan, not surveyed"
    assert len(read_markers(demo_run / "groundtruth/demo/markers.tsv")) == 2
    for view in ("v1", "v2"):
        folder = data / "demo/seq0" / view
        intrinsics = json.loads((folder / "intrinsics.json").read_text())
        assert intrinsics["rotate_upright_cw"] == 90 and intrinsics["width"] > intrinsics["height"]
        frames = sorted((folder / "images").glob("*.jpg"))
        trajectory = json.loads((folder / "trajectory.json").read_text())["frames"]
        assert len(frames) == row[f"{view}_start"] + truth["frames"] + (12 if view == "v1" else 19)
        assert 0 < len(frames) - len(trajectory) <= 5 + max(len(frames) // 50, 1)  # a gap and a few drops, as from SLAM
    assert not any((data / "demo").rglob("*.npz")), "ground truth must stay out of the inputs"


def test_rerun_is_a_no_op_and_forcerun_repeats_one_rule(demo_run):
    dry = snakemake(demo_run, "-n")
    assert dry.returncode == 0 and "Nothing to be done" in dry.stdout + dry.stderr
    forced = snakemake(demo_run, "-n", "--forcerun", "scene_mesh")
    text = forced.stdout + forced.stderr
    assert "scene_mesh" in text and "scene_colmap " not in text.split("Job stats")[-1]


def test_bad_config_stops_before_anything_runs(tmp_path):
    config = tiny_config()
    config["scene"]["tsdf"]["voxel_m"] = "fine"
    write_config(tmp_path, config)
    result = snakemake(tmp_path)
    assert result.returncode != 0
    assert "field 'scene.tsdf.voxel_m': 'fine' is not of type 'number'" in result.stdout + result.stderr
    assert not (tmp_path / "results").exists() and not (tmp_path / "data").exists()


def test_bad_sheet_row_stops_before_anything_runs(tmp_path):
    config = tiny_config()
    config["demo"]["enabled"] = False
    write_config(tmp_path, config)
    (tmp_path / "data").mkdir()
    (tmp_path / "data/sequences.tsv").write_text(
        "scene\tsequence\tindoor\tv1_start\tv2_start\tfailed\tcontacts\tskills\n"
        "office\ttake1\ttrue\t10\tsoon\tfalse\t[]\t[]\n"
    )
    result = snakemake(tmp_path)
    assert result.returncode != 0
    assert (
        "data/sequences.tsv, line 2 (scene 'office', sequence 'take1'), field 'v2_start': "
        "expected a whole frame index or empty, got 'soon'"
    ) in result.stdout + result.stderr
    assert not (tmp_path / "results").exists()


def test_one_broken_scene_does_not_stop_the_others(demo_run, tmp_path):
    """A user's own data (demo off): a good scene and one with a missing image, --keep-going."""
    config = tiny_config()
    config["demo"]["enabled"] = False
    config["truth_root"] = ""
    write_config(tmp_path, config)
    for scene in ("good", "broken"):
        shutil.copytree(demo_run / "data/demo/scene", tmp_path / "data" / scene / "scene")
    (tmp_path / "data/broken/scene/images/000004.jpg").unlink()
    rows = "".join(f"{s}\ttake1\ttrue\t1\t1\tfalse\t[]\t[]\n" for s in ("good", "broken"))
    (tmp_path / "data/sequences.tsv").write_text(
        "scene\tsequence\tindoor\tv1_start\tv2_start\tfailed\tcontacts\tskills\n" + rows
    )
    result = snakemake(tmp_path, "--keep-going", *(f"results/{s}/scene/mesh.ply" for s in ("good", "broken")))
    assert result.returncode != 0
    assert (tmp_path / "results/good/scene/mesh.ply").is_file()
    assert not (tmp_path / "results/broken/scene/frames.json").exists()
    log = (tmp_path / "logs/broken/scene_frames.log").read_text()
    assert "data/broken/scene/images/000004.jpg (scene 'broken', field frames[4].image): file not found" in log


def test_imported_keypoint_files_are_inputs_of_keypoints_2d(demo_run, tmp_path):
    shutil.copytree(demo_run, tmp_path, dirs_exist_ok=True, ignore=shutil.ignore_patterns(".snakemake"))
    config = tiny_config()
    config["keypoints"]["backend"] = "import"
    write_config(tmp_path, config)
    for view in ("v1", "v2"):
        folder = tmp_path / "data/demo/seq0" / view / "keypoints"
        folder.mkdir()
        for frame in range(len(list((tmp_path / "data/demo/seq0" / view / "images").glob("*.jpg")))):
            person = np.column_stack([100 + 5 * np.arange(17), 200 + 3 * np.arange(17), np.full(17, 0.8)])
            (folder / f"{view}_{frame:012d}_keypoints.json").write_text(
                json.dumps({"people": [{"pose_keypoints_2d": person.ravel().tolist()}]})
            )
    result = snakemake(tmp_path, "--until", "keypoints_2d")
    assert result.returncode == 0, result.stderr[-3000:]
    assert str(np.load(tmp_path / "results/demo/seq0/v1/keypoints.npz")["backend"]) == "import"
    again = snakemake(tmp_path, "-n", "--until", "keypoints_2d")  # the job stats list no keypoints_2d job
    assert again.returncode == 0 and not re.search(r"^keypoints_2d\s+\d+$", again.stdout, re.M), again.stdout[-2000:]
    replaced = tmp_path / "data/demo/seq0/v2/keypoints/v2_000000000003_keypoints.json"
    replaced.write_text(json.dumps({"people": [{}]}))  # a new file for one frame of one view
    dry = snakemake(tmp_path, "-n", "--until", "keypoints_2d")
    assert dry.returncode == 0 and "results/demo/seq0/v2/keypoints.npz" in dry.stdout
    assert "results/demo/seq0/v1/keypoints.npz" not in dry.stdout
