"""The monocular baseline's geometry (supplementary eq. 3-6), its file formats and its built-in human fit."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.geometry import look_at, rigid
from capture4d.io import InputError, write_npz
from capture4d.mono.align import (
    ChunkScene,
    chain_chunks,
    grow_chunks,
    procrustes,
    robust_procrustes,
    similarity_matrix,
    transform_cameras,
)
from capture4d.mono.evaluate import side_by_side, view_metrics
from capture4d.mono.formats import read_human, read_scene_chunk, write_human, write_scene_chunk
from capture4d.mono.human import camera_translation, fit_single_view, pelvis_rest, weak_perspective
from capture4d.mono.scale import metric_scale
from capture4d.mono.world import bodies_in_frame, chained, register_to_scene
from capture4d.settings import MonoAlign, MonoHuman, defaults

ALIGN, HUMAN = defaults(MonoAlign), defaults(MonoHuman)

K = np.array([[250.0, 0, 159.5], [0, 250.0, 119.5], [0, 0, 1]])
SIZE = (320, 240)
GRID = (60, 80)


def _similarity(rng):
    return float(rng.uniform(0.3, 3.0)), Rotation.random(random_state=rng).as_matrix(), rng.normal(size=3) * 2


def test_procrustes_recovers_a_similarity_exactly_and_with_outliers():
    rng = np.random.default_rng(1)
    source = rng.normal(size=(200, 3))
    s, rotation, translation = _similarity(rng)
    target = s * source @ rotation.T + translation
    fit = procrustes(source, target)
    assert fit[0] == pytest.approx(s, rel=1e-10)
    np.testing.assert_allclose(fit[1], rotation, atol=1e-10)
    np.testing.assert_allclose(fit[2], translation, atol=1e-9)
    bad = rng.choice(200, 40, replace=False)  # 20 % gross outliers bend the plain fit ...
    corrupted = target.copy()
    corrupted[bad] += rng.normal(size=(40, 3)) * 3
    assert abs(procrustes(source, corrupted)[0] - s) > 1e-3
    (rs, rr, rt), inliers = robust_procrustes(source, corrupted, rng=rng)  # ... not the robust one
    assert rs == pytest.approx(s, rel=1e-9)
    np.testing.assert_allclose(rr, rotation, atol=1e-9)
    np.testing.assert_allclose(rt, translation, atol=1e-8)
    assert not inliers[bad].any() and inliers.sum() == 160


def _ranges(frames, size, overlap, stationary=()):
    """grow_chunks' ranges where a chunk reconstructs unless it has fewer than 3 frames outside
    ``stationary`` (a phone panning on the spot: no parallax)."""

    def reconstruct(start, stop):
        moving = [f for f in range(start, stop) if f not in stationary]
        return None if len(moving) < 3 else ChunkScene(np.arange(start, stop), None, K, SIZE, None, None)

    return [r for r, _ in grow_chunks(frames, size, overlap, reconstruct)]


def test_chunks_cover_every_frame_with_the_overlap_and_grow_over_a_standstill():
    ranges = _ranges(100, 24, 8)
    assert ranges[0][0] == 0 and ranges[-1][1] == 100
    assert all(24 <= b - a <= 24 + 8 for a, b in ranges)
    assert all(a1 < b0 and b0 - a1 >= 8 for (_, b0), (a1, _) in zip(ranges, ranges[1:]))
    assert _ranges(10, 24, 8) == [(0, 10)]
    grown = _ranges(100, 12, 4, stationary=range(20, 60))
    assert all(len([f for f in range(a, b) if not 20 <= f < 60]) >= 3 for a, b in grown)
    assert any(b - a > 12 for a, b in grown) and grown[-1][1] == 100
    assert all(a1 < b0 and b0 - a1 >= 4 for (_, b0), (a1, _) in zip(grown, grown[1:]))
    with pytest.raises(RuntimeError, match="do not reconstruct"):
        _ranges(30, 12, 4, stationary=range(0, 30))
    with pytest.raises(ValueError, match="overlap"):
        _ranges(100, 8, 8)


def _render_depth(points, c2w):
    """A sparse depth map (GRID) of world points seen by a camera: the nearest per cell."""
    w2c = np.linalg.inv(c2w)
    cam = points @ w2c[:3, :3].T + w2c[:3, 3]
    cam = cam[cam[:, 2] > 0.1]
    pix = cam @ K.T
    u, v = pix[:, 0] / pix[:, 2], pix[:, 1] / pix[:, 2]
    col, row = ((u + 0.5) * GRID[1] / SIZE[0]).astype(int), ((v + 0.5) * GRID[0] / SIZE[1]).astype(int)
    inside = (col >= 0) & (col < GRID[1]) & (row >= 0) & (row < GRID[0])
    depth = np.full(GRID, np.inf)
    np.minimum.at(depth, (row[inside], col[inside]), cam[inside, 2])
    return np.where(np.isfinite(depth), depth, 0.0)


def _walk(frames):
    """Cameras walking along a curve through a box of scene points, looking ahead and to the side."""
    t = np.linspace(0, 1, frames)
    eyes = np.stack([4 * t, np.sin(2 * t), 1.5 + 0.1 * t], 1)
    return np.stack([look_at(e, e + np.array([1.0, 2.0, -0.2])) for e in eyes])


def test_chained_chunks_recover_a_known_trajectory():
    rng = np.random.default_rng(2)
    points = rng.uniform([-2, 3, 0], [7, 10, 3], size=(20000, 3))
    truth = _walk(40)
    depth = np.stack([_render_depth(points, c) for c in truth])
    chunks, similarities = [], []
    for k, (start, stop) in enumerate(_ranges(40, 12, 4)):
        s, rotation, translation = _similarity(rng)  # every chunk in its own frame and scale
        similarities.append(similarity_matrix(s, rotation, translation))
        d = depth[start:stop] * s
        # Wrong depths in a fifth of the cells of every other chunk (so that one side of each
        # boundary is wrong: two wrong depths on one ray can agree by chance).
        corrupt = (rng.random(d.shape) < 0.2) & (k % 2 == 1)
        factor = rng.uniform(1.5, 3.0, d.shape) ** rng.choice([-1, 1], d.shape)  # well off: not near the truth
        d = np.where(corrupt & (d > 0), d * factor, d)
        chunks.append(
            ChunkScene(
                np.arange(start, stop),
                transform_cameras(similarities[-1], truth[start:stop]),
                K,
                SIZE,
                d,
                (d > 0).astype(float),
            )
        )
    transforms, boundaries = chain_chunks(chunks, ALIGN.threshold, rng=rng)
    result = chained(chunks, transforms, 40)
    expected = transform_cameras(similarities[0], truth)  # the first chunk's frame
    np.testing.assert_allclose(result["c2w"][:, :3, 3], expected[:, :3, 3], atol=1e-6)
    np.testing.assert_allclose(result["c2w"][:, :3, :3], expected[:, :3, :3], atol=1e-8)
    assert len(boundaries) == len(chunks) - 1
    assert all(b["centre_gap_max"] < 1e-6 and b["rotation_gap_median_deg"] < 1e-5 for b in boundaries)
    assert all(0.75 < b["inlier_ratio"] < 0.85 for b in boundaries)
    wrong = chunks[2].depth * rng.uniform(0.3, 3.0, chunks[2].depth.shape)  # a chunk reconstructed wrong
    chunks[2] = ChunkScene(chunks[2].frame_ids, chunks[2].c2w, K, SIZE, wrong, chunks[2].confidence)
    with pytest.raises(ValueError, match=r"chunks 1 and 2 \(shared frames 16-19\): .* agree once aligned"):
        chain_chunks(chunks, ALIGN.threshold, min_inliers=0.3, rng=rng)


def test_metric_scale_recovers_a_known_scale():
    rng = np.random.default_rng(3)
    frames, units_per_metre = 5, 2.7
    points = np.concatenate([rng.uniform([-0.4, -0.9, 2.5], [0.4, 0.9, 3.5], (frames, 300, 3))], 0)
    depth = np.stack([_render_depth(p, np.eye(4)) for p in points]) * units_per_metre
    depth[0, :5] *= 2.0  # a few wrong map cells
    use = np.ones(points.shape[:2], bool)
    result = metric_scale(depth, (depth > 0).astype(float), K, SIZE, points, use)
    # A cell holds its nearest point: the others behind it read a little short, so not exact.
    assert result["scale"] == pytest.approx(units_per_metre, rel=0.01)
    assert result["points"] == frames * 300 and result["frames"] == frames
    found = metric_scale(depth, (depth > 0).astype(float), K, SIZE, points + [0.01, 0, 0], use, search_px=20)
    assert found["scale"] == pytest.approx(units_per_metre, rel=0.02)
    row = metric_scale(
        depth, (depth > 0).astype(float), K, SIZE, points + [0.01, 0, 0], use, search_px=20, same_row=True
    )  # the points moved along the rows: found there too
    assert row["scale"] == pytest.approx(units_per_metre, rel=0.02) and row["points"] >= found["points"] * 0.5
    with pytest.raises(ValueError, match="metric scale"):
        metric_scale(np.zeros_like(depth), np.zeros_like(depth), K, SIZE, points, use)


def test_scene_chunk_round_trips_and_refuses_a_bad_file(tmp_path):
    rng = np.random.default_rng(4)
    chunk = ChunkScene(np.arange(3, 9), _walk(6), K, SIZE, rng.uniform(0, 5, (6, *GRID)), rng.uniform(0, 1, (6, *GRID)))
    write_scene_chunk(tmp_path / "chunk_000.npz", chunk)
    back = read_scene_chunk(tmp_path / "chunk_000.npz")
    np.testing.assert_array_equal(back.frame_ids, chunk.frame_ids)
    np.testing.assert_allclose(back.c2w, chunk.c2w)
    np.testing.assert_allclose(back.depth, chunk.depth, rtol=1e-6)
    assert back.image_size == SIZE
    bad = tmp_path / "chunk_001.npz"
    write_npz(
        bad,
        frame_ids=chunk.frame_ids,
        c2w=chunk.c2w[:, :3],
        K=K,
        image_size=SIZE,
        depth=chunk.depth,
        confidence=chunk.confidence,
    )
    with pytest.raises(InputError) as err:
        read_scene_chunk(bad, "demo", "seq0")
    message = str(err.value)
    assert "\n" not in message and str(bad) in message and "field 'c2w'" in message and "'seq0'" in message
    write_npz(
        bad,
        frame_ids=chunk.frame_ids,
        c2w=chunk.c2w,
        K=K,
        image_size=SIZE,
        depth=chunk.depth,
        confidence=chunk.confidence * 2,
    )
    with pytest.raises(InputError, match="field 'confidence'"):
        read_scene_chunk(bad)


@pytest.fixture(scope="module")
def model():
    return BodyModel(load_body_model(STANDIN), dtype=torch.float64)


def test_human_round_trips_and_weak_perspective_inverts(tmp_path, model):
    rng = np.random.default_rng(5)
    betas = np.zeros(10)
    transl = rng.uniform([-0.5, -0.3, 2.0], [0.5, 0.3, 5.0], (7, 3))
    pelvis = pelvis_rest(model, betas)
    cam = weak_perspective(transl, pelvis, K)
    np.testing.assert_allclose(camera_translation(cam, pelvis, K), transl, atol=1e-12)
    human = {
        "frame_ids": np.arange(7),
        "global_orient": rng.normal(size=(7, 3)) * 0.3,
        "body_pose": rng.normal(size=(7, 23, 3)) * 0.1,
        "betas": betas,
        "cam": cam,
        "K": K,
        "valid": np.array([1, 1, 0, 1, 1, 1, 1], bool),
    }
    write_human(tmp_path / "human.npz", human)
    back = read_human(tmp_path / "human.npz")
    for key, value in human.items():
        np.testing.assert_allclose(back[key], value)
    flat = {**human, "body_pose": human["body_pose"].reshape(7, 69)}  # the 72-vector layout of VIMO/4D-Humans
    write_human(tmp_path / "flat.npz", flat)
    np.testing.assert_allclose(read_human(tmp_path / "flat.npz")["body_pose"], human["body_pose"])
    write_human(tmp_path / "bad.npz", {**human, "cam": -cam})
    with pytest.raises(InputError, match=r"bad.npz \(field 'cam'\): the weak-perspective scale"):
        read_human(tmp_path / "bad.npz")
    write_npz(tmp_path / "short.npz", **{k: v for k, v in human.items() if k != "betas"})
    with pytest.raises(InputError, match=r"short.npz: missing arrays \['betas'\]"):
        read_human(tmp_path / "short.npz")


def test_single_view_fit_finds_the_depth_from_the_body_size(model):
    """The built-in human backend: keypoints of the stand-in projected from known depths."""
    rng = np.random.default_rng(6)
    frames = 4
    away = np.array([0, 1, 0, 1], bool)
    rot = np.where(away[:, None, None], np.diag([-1.0, -1.0, 1.0]), np.diag([1.0, -1.0, -1.0]))
    turn = Rotation.from_euler("y", rng.uniform(-0.5, 0.5, (frames, 1))).as_matrix()
    body = {
        "global_orient": Rotation.from_matrix(turn @ rot).as_rotvec(),
        "body_pose": rng.normal(size=(frames, 23, 3)) * 0.05,
        "betas": np.zeros(10),
        "transl": np.stack(
            [rng.uniform(-0.3, 0.3, frames), rng.uniform(-0.1, 0.1, frames), rng.uniform(2.5, 5.0, frames)], 1
        ),
    }
    posed = model.pose(body)
    with torch.no_grad():
        points = model.keypoints(torch.as_tensor(posed["vertices"]), torch.as_tensor(posed["joints"])).numpy()
    pix = points @ K.T
    keypoints = np.concatenate([pix[..., :2] / pix[..., 2:], np.ones((*pix.shape[:2], 1))], -1)
    keypoints = np.concatenate([keypoints, np.zeros_like(keypoints[:1])])  # a last frame without a person
    fitted = fit_single_view(model, keypoints, K, HUMAN.min_conf, tuple(HUMAN.iterations), HUMAN.prior)
    transl = camera_translation(fitted["cam"], pelvis_rest(model, fitted["betas"]), K)
    np.testing.assert_allclose(transl[:frames, 2], body["transl"][:, 2], rtol=0.05)
    np.testing.assert_array_equal(fitted["facing_away"][:frames], away)
    assert np.all(fitted["reprojection_px"][:frames] < 3.0)
    assert fitted["valid"].tolist() == [True] * frames + [False]
    np.testing.assert_array_equal(fitted["cam"][frames], fitted["cam"][frames - 1])  # the nearest fitted frame's


def test_side_by_side_sets_both_results_of_the_same_view_beside_each_other():
    """mono_evaluate computes the two-view row itself, on the monocular view's own cameras, with the
    same metrics as the monocular row: the ratios compare like with like."""
    rng = np.random.default_rng(3)
    frames = 60
    truth_c2w = np.stack([look_at(np.array([3.0, t / 30, 1.5]), np.array([0.0, t / 30, 1.0])) for t in range(frames)])
    joints = rng.normal(size=(frames, 24, 3)) * 0.3 + np.array([0.0, 0.0, 1.0])
    feet = joints[:, :4]
    shifted = truth_c2w.copy()
    shifted[:, 0, 3] += 0.02  # the two-view camera centres 2 cm off, the monocular ones 20 cm
    far = truth_c2w.copy()
    far[:, 0, 3] += 0.2
    two_view = view_metrics(shifted, joints + 0.01, feet, truth_c2w, joints, feet, 30.0)
    monocular = view_metrics(far, joints + 0.03, feet, truth_c2w, joints, feet, 30.0)
    rows = {row["key"]: row for row in side_by_side(two_view, monocular)}
    assert rows["cam_center_err_m"]["two_view"] == pytest.approx(0.02)
    assert rows["cam_center_err_m"]["ratio"] == pytest.approx(10.0)
    assert rows["mpjpe_mm"]["ratio"] == pytest.approx(3.0)
    assert set(rows) == {
        "w_mpjpe_mm",
        "wa_mpjpe_mm",
        "mpjpe_mm",
        "rte_pct",
        "jitter",
        "foot_sliding_mm",
        "cam_center_err_m",
        "cam_rot_err_deg",
    }


def test_bodies_move_with_their_cameras_and_cameras_register_to_the_scene(model):
    rng = np.random.default_rng(7)
    frames = 12
    body = {
        "global_orient": rng.normal(size=(frames, 3)) * 0.5,
        "body_pose": rng.normal(size=(frames, 23, 3)) * 0.1,
        "betas": np.zeros(10),
        "transl": rng.uniform([-0.5, -0.5, 2], [0.5, 0.5, 4], (frames, 3)),
    }
    c2w = np.stack([rigid(Rotation.random(random_state=rng).as_matrix(), rng.normal(size=3)) for _ in range(frames)])
    moved = bodies_in_frame(model, body, c2w)  # the section 1.2 formula, per frame
    in_camera = model.pose(body)["joints"]
    np.testing.assert_allclose(
        moved["joints"], np.einsum("tij,tkj->tki", c2w[:, :3, :3], in_camera) + c2w[:, None, :3, 3], atol=1e-9
    )
    scene = rigid(Rotation.random(random_state=rng).as_matrix(), [3.0, -1.0, 0.5])
    anchors = {t: scene @ c2w[t] for t in range(0, frames, 2)}
    anchors[4] = rigid(np.eye(3), [9.0, 9.0, 9.0]) @ anchors[4]  # a wrong registration
    matrix, report = register_to_scene(c2w, anchors, ALIGN.world.threshold_m, rng=rng)
    np.testing.assert_allclose(matrix, scene, atol=1e-9)
    assert report["inlier_anchors"] == 5 and report["scale_to_scene"] == pytest.approx(1.0)
