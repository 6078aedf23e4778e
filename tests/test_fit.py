import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.demo.capture import demo_motion
from capture4d.demo.room import build_room
from capture4d.body.skeleton import JOINT_INDEX, KEYPOINTS
from capture4d.body.soles import foot_vertex_sets
from capture4d.human import evaluate as metrics
from capture4d.human.fit import FitWeights, GMMPrior, fit, foot_hull_vertices, height_lookup, initial_guess
from capture4d.human.stance import StanceSettings, foot_contact, ground_for_feet
from capture4d.logs import Progress

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def truth():
    """Two seconds of the demo's walk, with a known non-zero shape."""
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    betas = torch.tensor([0.5, -0.3, 0.4, 0, 0.2, 0, 0, 0, 0, 0], dtype=torch.float64)
    _, motion = demo_motion(model, betas, build_room(0), 30.0)
    frames = slice(15, 75)
    params = {k: torch.as_tensor(motion[k][frames]) for k in ("global_orient", "body_pose", "transl")}
    with torch.no_grad():
        out = model(params["global_orient"], params["body_pose"], betas, params["transl"])
        coco = model.keypoints(out["vertices"], out["joints"]).numpy()
    return model, coco, out["joints"].numpy(), model.feet(out["vertices"]).numpy(), betas.numpy()


def _flat_floor():
    return {"height": np.zeros((60, 60), np.float32), "x": np.arange(60) * 0.1 - 1, "y": np.arange(60) * 0.1 - 1,
            "cell_m": 0.1, "floor_z": 0.0}


def test_initial_guess_faces_the_right_way(truth):
    model, coco, joints, _, _ = truth
    guess = initial_guess(model, torch.as_tensor(coco))
    with torch.no_grad():
        out = model(guess["global_orient"], guess["body_pose"], guess["betas"], guess["transl"])
    pelvis_error = np.linalg.norm(out["joints"][:, 0].numpy() - joints[:, 0], axis=1)
    assert np.median(pelvis_error) < 0.05
    hips = out["joints"][:, 1] - out["joints"][:, 2]  # left minus right hip
    truth_hips = joints[:, 1] - joints[:, 2]
    assert np.all(np.einsum("ij,ij->i", hips.numpy(), truth_hips) > 0)


def _fit_clean(truth, **weights):
    model, coco, _, _, _ = truth
    return fit(model, coco, np.ones(coco.shape[:2]), np.zeros((0, len(coco), len(KEYPOINTS), 3)),
               np.zeros((0, len(coco), 3, 4)), _flat_floor(), 30.0, FitWeights(reprojection=0.0, **weights))


def test_fit_recovers_known_motion_from_clean_keypoints(truth):
    _, coco, joints, _, betas = truth
    result = _fit_clean(truth, feet_still=0.0)
    assert metrics.mpjpe(result["keypoints"], coco) < 2.0  # mm
    assert metrics.mpjpe(result["joints"], joints) < 10.0
    assert result["history"]["stage_b"][-1] < result["history"]["stage_b_wide"][0]
    assert np.abs(result["betas"][:3] - betas[:3]).max() < 0.5


def test_scene_terms_cost_little_on_clean_keypoints(truth):
    _, coco, joints, feet, _ = truth
    result = _fit_clean(truth)
    assert metrics.mpjpe(result["keypoints"], coco) < 15.0  # the contact term holds heels down a little long
    assert result["feet"][..., 2].min() > -0.025  # a soft constraint: at most a little into the floor


def test_no_foot_vertex_sinks_into_a_raised_floor(truth):
    # The keypoints put the soles on z = 0; the scene says the floor is 2 cm higher. The
    # scene term covers every vertex of both feet (toes and heel edges included), not just
    # their heel and toe points, and keeps them within a few millimetres of the surface.
    model, coco, _, _, _ = truth
    floor = _flat_floor()
    floor["height"] += 0.02
    result = fit(model, coco, np.ones(coco.shape[:2]), np.zeros((0, len(coco), len(KEYPOINTS), 3)),
                 np.zeros((0, len(coco), 3, 4)), floor, 30.0, FitWeights(reprojection=0.0, feet_still=0.0))
    feet = model.pose(result)["vertices"][:, np.concatenate(foot_vertex_sets(model.weights.numpy()))]
    assert feet[..., 2].min() > 0.02 - 0.005
    assert metrics.mpjpe(result["keypoints"], coco) < 25.0  # mm: the body rose with its feet


def test_height_lookup():
    grid = _flat_floor()
    grid["height"][30:, 30:] = 0.45  # a box
    xy = torch.tensor([[0.0, 0.0], [2.5, 2.5], [1.98, 2.5]])
    np.testing.assert_allclose(height_lookup(grid, xy).numpy()[:2], [0.0, 0.45])
    assert height_lookup(grid, xy).numpy()[2] > 0.3  # beside the box, interpolation raises the floor
    ground = ground_for_feet(grid)
    assert height_lookup(ground, xy).numpy()[2] == 0.0  # the feet's ground does not
    # ... and it is continuous across the cells, which the lowest of four corners is not.
    across = torch.stack([torch.linspace(1.9, 2.2, 301), torch.full((301,), 2.5)], -1)
    assert np.abs(np.diff(height_lookup(ground, across).numpy())).max() < 1.01 * 0.45 * 0.001 / 0.1  # the slope


def test_gmm_prior_prefers_the_mean():
    rng = np.random.default_rng(0)
    means = rng.normal(0, 0.2, (3, 69))
    covars = np.stack([np.eye(69) * 0.05] * 3)
    prior = GMMPrior(means, covars, np.array([0.5, 0.3, 0.2]))
    at_mean = prior(torch.as_tensor(means[:1]).reshape(1, 23, 3))
    away = prior(torch.as_tensor(means[:1] + 0.5).reshape(1, 23, 3))
    assert at_mean < away


def test_foot_keypoints_set_the_feet_orientation(truth):
    # The ankles alone leave a foot free to turn about its ankle; the heel and toe keypoints fix it.
    model, keypoints, _, feet, _ = truth
    errors = {}
    ankles_only = np.ones(keypoints.shape[:2])
    ankles_only[:, 17:] = 0.0
    for name, weights in (("with feet", np.ones(keypoints.shape[:2])), ("ankles only", ankles_only)):
        result = fit(model, keypoints, weights, np.zeros((0, len(keypoints), len(KEYPOINTS), 3)),
                     np.zeros((0, len(keypoints), 3, 4)), _flat_floor(), 30.0, FitWeights(reprojection=0.0))
        errors[name] = np.linalg.norm(result["feet"] - feet, axis=-1).mean()
    assert errors["with feet"] < 0.005
    assert errors["with feet"] < 0.5 * errors["ankles only"]


def _walking_feet(fps=30.0, steps=6, rng=None):
    """Keypoints (T, 23, 3) of a synthetic walk: each foot 0.6 s still on the floor, then 0.4 s
    swinging 0.7 m forward and 10 cm up, the feet half a cycle apart; its true stance (T, 4)."""
    cycle = int(fps)  # 1 s per step cycle
    t = np.arange(steps * cycle)
    keypoints = np.zeros((len(t), len(KEYPOINTS), 3))
    stance = np.zeros((len(t), 4), bool)
    for side, (heel, toe, ankle), phase in ((0, (19, 17, 15), 0), (1, (22, 20, 16), cycle // 2)):
        u = ((t + phase) % cycle) / cycle  # 0..0.6 stance, 0.6..1 swing
        n = (t + phase) // cycle
        swing = np.clip((u - 0.6) / 0.4, 0, 1)
        x = 0.7 * (n + swing)
        z = 0.1 * np.sin(np.pi * swing)
        for index, dx, dz in ((heel, 0.0, 0.01), (toe, 0.2, 0.01), (ankle, 0.05, 0.08)):
            keypoints[:, index] = np.stack([x + dx, 0.2 * side + 0 * x, z + dz], -1)
        stance[:, 2 * side:2 * side + 2] = (u < 0.6)[:, None]
    if rng is not None:
        keypoints += rng.normal(0, 0.01, keypoints.shape)  # 1 cm triangulation noise
    return keypoints, stance


def test_stance_from_walking_feet():
    keypoints, stance = _walking_feet(rng=np.random.default_rng(0))
    contact = foot_contact(keypoints, 30.0, _flat_floor())
    assert contact.shape == stance.shape
    assert not (contact & ~stance).any()  # never in contact while swinging
    assert (contact == stance).mean() > 0.85  # stance found but for its edges
    # a box under the second half: stance on top of it is still stance
    box = _flat_floor()
    box["height"][:, :] = 0.3
    raised = keypoints + [0, 0, 0.3]
    assert (foot_contact(raised, 30.0, box) == contact).mean() > 0.98


def test_stance_falls_back_to_the_ankles():
    keypoints, stance = _walking_feet(rng=np.random.default_rng(1))
    valid = np.ones(keypoints.shape[:2], bool)
    valid[:, 17:] = False  # a detector without feet
    keypoints[:, 17:] = np.nan
    contact = foot_contact(keypoints, 30.0, _flat_floor(), valid)
    assert not (contact & ~stance).any() and (contact == stance).mean() > 0.8


def test_stance_hysteresis_holds_through_noise():
    # A foot standing still whose speed flickers around the entry threshold stays in contact.
    keypoints = np.zeros((60, len(KEYPOINTS), 3))
    settings = StanceSettings(smooth_s=0.0)
    keypoints[:, 19, 0] = np.cumsum(np.where(np.arange(60) % 2, 0.3, 0.2)) / 30  # 0.2-0.3 m/s
    flicker = foot_contact(keypoints, 30.0, _flat_floor(), settings=settings)[:, 0]
    assert flicker[1:-1].all()
    keypoints[30:, 19, 0] += np.arange(30) * 0.02  # then off at 0.6+ m/s
    assert not foot_contact(keypoints, 30.0, _flat_floor(), settings=settings)[32:, 0].any()


def test_fit_stops_on_convergence_and_logs_progress(truth, caplog):
    model, coco, _, _, _ = truth
    short = coco[:20]
    caplog.set_level(logging.INFO, logger="capture4d")
    result = fit(model, short, np.ones(short.shape[:2]), np.zeros((0, len(short), len(KEYPOINTS), 3)),
                 np.zeros((0, len(short), 3, 4)), _flat_floor(), 30.0, FitWeights(reprojection=0.0),
                 iterations=(20, 200), tolerance=1e-2)
    assert result["iterations"]["stage_b"] < 200  # stopped on convergence, not the budget
    assert metrics.mpjpe(result["keypoints"], short) < 20.0
    lines = [r.getMessage() for r in caplog.records]
    for stage in ("stage_a", "stage_b_wide", "stage_b"):
        assert any(line.startswith(f"fit {stage}: ") and "done in" in line for line in lines)


def test_hull_vertices_hold_each_foot_lowest_point(truth):
    model, _, _, _, _ = truth
    hull = set(foot_hull_vertices(model).tolist())
    feet = np.concatenate(foot_vertex_sets(model.weights.numpy()))
    assert hull < set(feet.tolist()) and len(hull) < 0.5 * len(feet)
    rng = np.random.default_rng(0)
    body_pose = np.zeros((50, 23, 3))
    for side in ("left_ankle", "right_ankle", "left_foot", "right_foot"):
        body_pose[:, JOINT_INDEX[side] - 1] = rng.uniform(-0.35, 0.35, (50, 3))
    posed = model.pose({"global_orient": rng.normal(0, 1, (50, 3)), "body_pose": body_pose, "betas": np.zeros(10),
                        "transl": np.zeros((50, 3))})["vertices"]
    for side in foot_vertex_sets(model.weights.numpy()):
        lowest = side[posed[:, side, 2].argmin(1)]
        assert set(lowest.tolist()) <= hull


def test_gmm_prior_follows_the_fit_dtype():
    prior = GMMPrior(np.zeros((2, 69)), np.stack([np.eye(69)] * 2), np.array([0.5, 0.5])).to("cpu", torch.float32)
    assert prior(torch.zeros(3, 23, 3)).dtype == torch.float32


def test_limit_threads_sizes_torch_and_sleeps_idle_workers(tmp_path):
    # As a rule runs a script: Snakemake's preamble defines `snakemake`, then _checkout is imported first.
    script = tmp_path / "job.py"
    script.write_text(
        "import sys, types\n"
        f"sys.path.insert(0, {str(ROOT / 'scripts')!r})\n"
        "snakemake = types.SimpleNamespace(threads=1)\n"
        "import _checkout\n"
        "import os, torch\n"
        "from capture4d.logs import run_stage\n"
        f"run_stage({str(tmp_path / 'job.log')!r}, lambda: None)\n"
        "print(torch.get_num_threads(), torch.get_num_interop_threads(), os.environ['OMP_WAIT_POLICY'],"
        " os.environ['OPENBLAS_NUM_THREADS'])\n")
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.split() == ["1", "1", "PASSIVE", "1"]


def test_progress_lines_at_most_every_few_seconds(caplog):
    caplog.set_level(logging.INFO, logger="capture4d")
    progress = Progress("fit stage_x", 1000, every_s=3600)
    for step in range(1, 101):
        progress(step, loss=1.0 / step)
    progress.done(100, loss=0.01)
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 2  # the first (so the loop's start shows) and the last
    assert lines[0].startswith("fit stage_x: 1/1000 iterations, loss 1")
    assert lines[1].startswith("fit stage_x: 100/1000 iterations, loss 0.01, done in")
