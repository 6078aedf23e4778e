"""Quality control: metrics worked out by hand, figures as valid PNGs, sequence QC, dataset stats, pages."""

import base64
from dataclasses import replace
import html
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from capture4d.geometry import look_at, project
from capture4d.qc import figures
from capture4d.qc.captions import figure_caption
from capture4d.qc.dataset import FAILED_REASON, dataset_statistics, plot_figure3, sequence_table, write_tsv
from capture4d.geometry import reprojection_px
from capture4d.qc.metrics import check, floor_area_m2, foot_sliding_mm, path_length_m
from capture4d.qc.overview import key_numbers, overview_html
from capture4d.qc.sequence import sequence_qc
from capture4d.settings import Qc, defaults

ROOT = Path(__file__).resolve().parents[1]
K = np.array([[100.0, 0, 50], [0, 100.0, 50], [0, 0, 1]])
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
QC = defaults(Qc)


def _assert_png(path):
    assert Path(path).read_bytes()[:8] == PNG_SIGNATURE
    image = imread(path)
    assert image.ndim == 3 and min(image.shape[:2]) > 100


def test_reprojection_error_by_hand():
    # Camera at the origin looking down +z: (0.2, 0, 2) lands at (50 + 100 * 0.1, 50) = (60, 50).
    points = np.array([[[0.2, 0.0, 2.0]], [[1.0, 0.0, 2.0]]])
    c2w = np.stack([np.eye(4), np.eye(4)])
    c2w[1, 0, 3] = 1.0  # the second frame's camera moved 1 m along x: the point is straight ahead
    keypoints = np.array([[[63.0, 54.0, 0.9]], [[50.0, 50.0, 0.9]]])
    np.testing.assert_allclose(reprojection_px(points, K, c2w, keypoints), [[5.0], [0.0]], atol=1e-12)


def test_path_length_ignores_jitter_between_samples():
    frames = np.arange(14)
    zigzag = np.stack([0.1 * frames, 0.01 * (-1) ** frames], 1)  # 1 cm jitter on every frame
    # At 30 fps, samples every 0.2 s are frames 0, 6, 12 and the last, 13: 0.6 + 0.6 + hypot(0.1, 0.02).
    assert path_length_m(zigzag, fps=30) == pytest.approx(1.2 + np.hypot(0.1, 0.02))
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert path_length_m(square, fps=5) == pytest.approx(2.0)  # 0.2 s is one frame at 5 fps


def test_floor_area_counts_floor_level_cells():
    height = np.full((4, 5), 0.01)  # 20 cells of 10 cm: 10 floor ...
    height[0, :3] = np.nan  # ... 3 without surface,
    height[1, :4] = 0.5  # 4 table top,
    height[2, :3] = 0.04  # and 3 more floor within 5 cm.
    assert floor_area_m2(height, cell_m=0.1, floor_z=0.0) == pytest.approx(13 * 0.01)


def test_foot_sliding_only_between_contact_frames():
    feet = np.zeros((3, 1, 3))
    feet[:, 0, 0] = [0.0, 0.002, 0.005]
    sliding = foot_sliding_mm(feet, np.array([[True], [True], [False]]))
    assert sliding[0, 0] == pytest.approx(2.0) and np.isnan(sliding[1, 0])


def test_check_flags():
    assert check(1.5, 2.0, at_most=True)["flag"] == "pass"
    assert check(0.4, 0.5, at_most=False) == {"value": 0.4, "threshold": 0.5, "rule": "at_least", "flag": "warn"}
    assert check(None, 2.0, at_most=True)["flag"] == "warn"


def test_figures_write_valid_pngs(tmp_path):
    rng = np.random.default_rng(0)
    views, fps, frames = ["v1", "v2"], 30.0, 20
    figures.registration(
        tmp_path / "registration.png",
        views,
        np.array([1.0, 0.4]),
        {"registered": np.array([0.3, 0.5]), "trajectory": np.array([1.0, 2.5])},
        0.5,
        2.0,
    )
    figures.keypoints(
        tmp_path / "keypoints.png",
        views,
        [f"j{i}" for i in range(17)],
        fps,
        rng.uniform(0, 1, (2, frames, 17)),
        rng.uniform(0, 10, (2, frames, 17)),
        rng.uniform(0, 10, (2, frames, 17)),
        0.6,
        8.0,
    )
    figures.fit_losses(
        tmp_path / "fit_losses.png",
        ["a", "b"],
        np.array([10.0, 5.0]),
        np.array([1.0, 0.5]),
        ["keypoints3d", "shape"],
        np.array([0.5, 0.0]),
    )
    sliding = rng.uniform(0, 3, (frames - 1, 4))
    figures.feet(
        tmp_path / "feet.png", ["lh", "lt", "rh", "rt"], fps, rng.uniform(size=(frames, 4)) > 0.5, sliding, 5.0
    )
    height = np.zeros((10, 12))
    height[:3, :3] = 0.45
    height[9, :] = np.nan
    xy = np.stack([np.linspace(0.1, 0.5, frames), np.linspace(0.1, 0.4, frames)], 1)
    figures.top_view(
        tmp_path / "top_view.png",
        height,
        np.arange(12) * 0.05,
        np.arange(10) * 0.05,
        0.05,
        {"v1": xy + 0.05, "v2": xy - 0.05},
        xy,
        {"0": np.array([0.1, 0.1])},
    )
    figures.histograms(tmp_path / "hist.png", {"a (m)": np.array([1.0, 2.0, 2.5]), "b (s)": np.array([3.0])})
    for name in ("registration", "keypoints", "fit_losses", "feet", "top_view", "hist"):
        _assert_png(tmp_path / f"{name}.png")
    assert not list(tmp_path.glob(".*"))  # atomic writes leave no temporary files


def _synthetic_sequence(frames=12):
    """Two cameras watching joints walk 1 m along x; v1's keypoints are 3, 4 px off, v2's exact."""
    t = np.arange(frames) / 30
    rng = np.random.default_rng(1)
    joints = rng.uniform(-0.3, 0.3, (23, 3)) + np.array([0.0, 0.0, 1.0])
    joints = joints[None] + np.stack([t * 30 / (frames - 1), 0 * t, 0 * t], 1)[:, None]
    joints[:, 17:] = [0.1, 0.0, 0.02]  # the foot keypoints stand still on the floor: every frame is stance
    cameras = {
        "v1": {"K": K, "c2w": np.array([look_at(np.array([0.5, -4.0, 1.5]), np.array([0.5, 0, 1]))] * frames)},
        "v2": {"K": K, "c2w": np.array([look_at(np.array([5.0, 0.0, 1.5]), np.array([0.5, 0, 1]))] * frames)},
    }
    keypoints2d = []
    for view, offset in (("v1", (3.0, 4.0)), ("v2", (0.0, 0.0))):
        pix = np.stack([project(frame, K, c2w)[0] for frame, c2w in zip(joints, cameras[view]["c2w"])]) + offset
        keypoints2d.append(np.concatenate([pix, np.full((frames, 23, 1), 0.9)], -1))
    feet = np.zeros((frames, 4, 3))
    feet[:, :, 0] = np.arange(frames)[:, None] * 0.001  # the fitted feet slide 1 mm per frame
    body = {
        "joints": np.repeat(joints[:, :1], 24, axis=1),
        "keypoints": joints,
        "feet": feet,
        "contact": np.zeros((frames, 4), bool),  # the fit's: not used
    }
    fit_report = {
        "stages": {"stage_a": {"start": 2.0, "end": 1.0}, "stage_b": {"start": 1.0, "end": 0.5}},
        "terms": {"keypoints3d": 0.4, "shape": 0.1},
    }
    registrations = {
        v: {
            "registered_ratio": ratio,
            "reprojection_px_registered_median": 0.3,
            "reprojection_px_trajectory_median": 1.0,
        }
        for v, ratio in (("v1", 1.0), ("v2", 0.25))
    }
    sync = {
        "frames": frames,
        "fps": 30.0,
        "start": {"v1": 10, "v2": 5},
        "proposal": {"v1": {"start": 10}, "v2": {"start": 9}},
        "disagreement_frames": {"v1": 0, "v2": -4},
    }
    contact = {
        "status": "within_tolerance",
        "residual_before_m": 0.02,
        "residual_after_m": 0.004,
        "yaw_deg": 0.3,
        "markers": {"0": {"position": [0.0, 0.0, 0.0], "source": "detected"}},
    }
    heightmap = {
        "height": np.zeros((20, 30)),
        "x": np.arange(30) * 0.1 - 1,
        "y": np.arange(20) * 0.1 - 1,
        "cell_m": np.array(0.1),
        "floor_z": np.array(0.0),
    }
    kp3d = {"joints": joints, "valid": np.ones((frames, 23), bool), "keypoints2d": np.stack(keypoints2d)}
    return dict(
        registrations=registrations,
        cameras=cameras,
        aligned_cameras=cameras,
        keypoints3d=kp3d,
        body=body,
        fit_report=fit_report,
        sync=sync,
        contact=contact,
        heightmap=heightmap,
    )


def _run_sequence_qc(tmp_path, **overrides):
    paths = {name: tmp_path / f"{name}.png" for name in ("registration", "keypoints", "fit_losses", "feet", "top_view")}
    qc = sequence_qc(**{**_synthetic_sequence(), **overrides}, settings=QC, figure_paths=paths)
    return qc, paths


def test_sequence_qc_numbers_and_checks(tmp_path):
    qc, paths = _run_sequence_qc(tmp_path)
    for path in paths.values():
        _assert_png(path)
    assert qc["keypoints"]["v1"]["fitted_px"]["median"] == pytest.approx(5.0)
    assert qc["keypoints"]["v2"]["triangulated_px"]["median"] == pytest.approx(0.0, abs=1e-9)
    assert qc["feet"]["sliding_mm_per_frame"]["mean"] == pytest.approx(1.0)
    assert qc["trajectory_length_m"]["cameras"] == {"v1": 0.0, "v2": 0.0}
    assert qc["duration_s"] == pytest.approx(0.4)
    assert qc["fit"]["stages"]["stage_a"] == {"start": 2.0, "end": 1.0}
    flags = {name: c["flag"] for name, c in qc["checks"].items()}
    assert flags == {
        "registered_ratio_v1": "pass",
        "registered_ratio_v2": "warn",
        "registration_px_v1": "pass",
        "registration_px_v2": "pass",
        "reprojection_px_v1": "pass",
        "reprojection_px_v2": "pass",
        "foot_sliding_mm": "pass",
        "sync_disagreement_frames_v1": "pass",
        "sync_disagreement_frames_v2": "warn",
        "contact_residual_m": "pass",
    }
    assert qc["status"] == "warn"
    assert qc["checks"]["contact_residual_m"]["value"] == 0.02  # the unaligned result was kept


def test_sequence_qc_pelvis_path(tmp_path):
    qc, _ = _run_sequence_qc(tmp_path)
    # The pelvis (body joint 0) walks 1 m along x over the 12 frames.
    assert qc["trajectory_length_m"]["human"] == pytest.approx(1.0)


def _qc_report(duration_s, cameras, human, warn=()):
    checks = {"registered_ratio_v1": check(1.0, 0.5, at_most=False)}
    checks.update({name: check(9.0, 8.0, at_most=True) for name in warn})
    return {
        "duration_s": duration_s,
        "trajectory_length_m": {"cameras": cameras, "human": human},
        "checks": checks,
        "status": "warn" if warn else "pass",
    }


def test_dataset_stats_on_two_sequences(tmp_path):
    qcs = {
        ("a", "s1"): _qc_report(10.0, {"v1": 3.0, "v2": 4.0}, 6.0),
        ("b", "s2"): _qc_report(20.0, {"v1": 5.0, "v2": 2.0}, 8.0, warn=("reprojection_px_v2",)),
    }
    stats = dataset_statistics(qcs, {"a": 12.5, "b": 30.0}, failed=[("b", "s3", FAILED_REASON)])
    quantities = stats["quantities"]
    assert quantities["camera trajectory length (m)"]["values"] == [3.0, 4.0, 5.0, 2.0]
    assert quantities["human trajectory length (m)"]["mean"] == pytest.approx(7.0)
    assert quantities["scene floor area (m²)"]["total"] == pytest.approx(42.5)
    assert quantities["sequence duration (s)"]["total"] == pytest.approx(30.0)
    assert (stats["sequences"], stats["scenes"]) == (2, 2)
    assert stats["failed"] == [{"scene": "b", "sequence": "s3", "reason": FAILED_REASON}]
    assert stats["warned"] == [{"scene": "b", "sequence": "s2", "checks": ["reprojection_px_v2"]}]

    columns, rows = sequence_table(stats, ("v1", "v2"))
    assert len(rows) == 3 and all(len(row) == len(columns) for row in rows)
    assert rows[1][-1] == "warn: reprojection_px_v2" and rows[2][2] == "failed"
    write_tsv(tmp_path / "sequences.tsv", columns, rows)
    lines = (tmp_path / "sequences.tsv").read_text().splitlines()
    assert lines[0].split("\t") == columns and lines[1].split("\t")[3] == "10.000"
    plot_figure3(tmp_path / "figure3.png", stats)
    _assert_png(tmp_path / "figure3.png")


def test_overview_embeds_figures_and_table(tmp_path):
    qc, paths = _run_sequence_qc(tmp_path)
    replay = {
        "penetration_m": {"median": 0.02, "p95": 0.09, "max": 0.1},
        "foot_contact_ratio": [0.9, 0.8],
        "foot_sliding_mm": 12.0,
        "tracking_perturbed": {"median": 0.5},
        "skills": [{"skill": "sit", "start": 1, "end": 5, "mean": 0.85}],
    }
    contact = _synthetic_sequence()["contact"]
    detector = {
        "backend": "mediapipe",
        "detection_rate": 0.99,
        "median_px": 4.5,
        "p90_px": 11.0,
        "groups": {"face": {"median_px": 5.0, "p90_px": 9.0}, "feet": {"median_px": 6.0, "p90_px": 14.0}},
    }
    monocular = {"view": "v1", "table": [{"metric": "W-MPJPE (mm)", "two_view": 71.5, "monocular": 250.0}]}
    rows = key_numbers(
        qc,
        contact,
        replay,
        evaluation={"mpjpe_mm": 22.5, "views": {"v1": {}}, "keypoints_2d": {"v1": detector}, "monocular": monocular},
    )
    captions = {name: figure_caption(name, QC) for name in paths}
    page = overview_html("QC of a/s1", qc["status"], rows, paths, captions)
    images = re.findall(r"src='data:image/png;base64,([^']+)'", page)
    assert [base64.b64decode(data) for data in images] == [Path(p).read_bytes() for p in paths.values()]
    assert "<td>mpjpe_mm</td><td>22.5</td>" in page
    assert (
        "<td>2D keypoints vs truth (mediapipe)</td><td>v1 detection rate, median / p90 (px)</td><td>0.99, 4.5 / 11</td>"
    ) in page
    assert "<td>face 5/9, feet 6/14</td>" in page
    assert "<td>two-view vs monocular (v1)</td><td>W-MPJPE (mm)</td><td>71.5 vs 250</td>" in page
    assert "<td>skill sit frames 1-5 (mean reward)</td><td>0.85</td>" in page
    assert "registered_ratio_v2" in page and "class='warn'" in page
    for caption in captions.values():
        assert html.escape(caption) in page


def test_captions_state_the_configured_thresholds():
    """The overview's captions are the report's caption files rendered with the QC settings, as
    Snakemake renders them into the report: a changed threshold changes what both say."""
    assert "at least 50% of the sampled frames registered, trajectory residuals at most 2.0 px" in figure_caption(
        "registration", QC
    )
    stricter = replace(QC, min_registered_ratio=0.8, max_reprojection_px=5.0, max_foot_sliding_mm=3.0)
    assert "at least 80% of the sampled frames" in figure_caption("registration", stricter)
    assert "median error at most 5.0 px" in figure_caption("keypoints", stricter)
    assert "mean sliding at most 3.0 mm per frame" in figure_caption("feet", stricter)
    assert "{{" not in "".join(figure_caption(name, QC) for name in ("fit_losses", "sync", "top_view", "overview"))
