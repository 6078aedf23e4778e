import logging
import os
from dataclasses import replace
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from capture4d.body import jacobian
from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.demo.capture import demo_motion
from capture4d.demo.room import build_room
from capture4d.body.skeleton import JOINT_INDEX, KEYPOINTS
from capture4d.body.soles import foot_vertex_sets
from capture4d.human import evaluate as metrics
from capture4d.human import fit as fit_module
from capture4d.body.prior import GMMPrior
from capture4d.human.fit import fit, foot_hull_vertices, height_lookup, initial_guess
from capture4d.human.normal import NormalEquations, solve
from capture4d.human.stance import foot_contact, ground_for_feet
from capture4d.logs import Progress, heartbeat
from capture4d.settings import FitWeights, Stance, defaults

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
    return {
        "height": np.zeros((60, 60), np.float32),
        "x": np.arange(60) * 0.1 - 1,
        "y": np.arange(60) * 0.1 - 1,
        "cell_m": 0.1,
        "floor_z": 0.0,
    }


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
    return fit(
        model,
        coco,
        np.ones(coco.shape[:2]),
        np.zeros((0, len(coco), len(KEYPOINTS), 3)),
        np.zeros((0, len(coco), 3, 4)),
        _flat_floor(),
        30.0,
        replace(defaults(FitWeights), reprojection=0.0, **weights),
    )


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
    result = fit(
        model,
        coco,
        np.ones(coco.shape[:2]),
        np.zeros((0, len(coco), len(KEYPOINTS), 3)),
        np.zeros((0, len(coco), 3, 4)),
        floor,
        30.0,
        replace(defaults(FitWeights), reprojection=0.0, feet_still=0.0),
    )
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
        result = fit(
            model,
            keypoints,
            weights,
            np.zeros((0, len(keypoints), len(KEYPOINTS), 3)),
            np.zeros((0, len(keypoints), 3, 4)),
            _flat_floor(),
            30.0,
            replace(defaults(FitWeights), reprojection=0.0),
        )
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
        stance[:, 2 * side : 2 * side + 2] = (u < 0.6)[:, None]
    if rng is not None:
        keypoints += rng.normal(0, 0.01, keypoints.shape)  # 1 cm triangulation noise
    return keypoints, stance


def test_stance_from_walking_feet():
    keypoints, stance = _walking_feet(rng=np.random.default_rng(0))
    contact = foot_contact(keypoints, 30.0, _flat_floor(), None, defaults(Stance))
    assert contact.shape == stance.shape
    assert not (contact & ~stance).any()  # never in contact while swinging
    assert (contact == stance).mean() > 0.85  # stance found but for its edges
    # a box under the second half: stance on top of it is still stance
    box = _flat_floor()
    box["height"][:, :] = 0.3
    raised = keypoints + [0, 0, 0.3]
    assert (foot_contact(raised, 30.0, box, None, defaults(Stance)) == contact).mean() > 0.98


def test_stance_rests_on_a_keypoints_usual_height_not_its_lowest_readings():
    # A detector that reads the left big toe 10 cm lower in two of its stances than in the others
    # (MediaPipe's on the demo stood about 10 cm above its lowest readings for most of its
    # stance): the toe's resting height is where it usually is when still, not its lowest.
    keypoints, stance = _walking_feet(rng=np.random.default_rng(2))
    edges = np.flatnonzero(np.diff(np.r_[0, stance[:, 1].astype(int), 0]))
    for start, stop in list(zip(edges[::2], edges[1::2]))[::3]:
        keypoints[start:stop, KEYPOINTS.index("left_big_toe"), 2] -= 0.10
    contact = foot_contact(keypoints, 30.0, _flat_floor(), None, defaults(Stance))
    assert not (contact & ~stance).any()  # never in contact while swinging
    found = (contact & stance).sum(0) / stance.sum(0)
    assert np.all(found > 0.7)  # with its 5th percentile as the resting height: 0.27 of the toe's stance


def test_stance_falls_back_to_the_ankles():
    keypoints, stance = _walking_feet(rng=np.random.default_rng(1))
    valid = np.ones(keypoints.shape[:2], bool)
    valid[:, 17:] = False  # a detector without feet
    keypoints[:, 17:] = np.nan
    contact = foot_contact(keypoints, 30.0, _flat_floor(), valid, defaults(Stance))
    assert not (contact & ~stance).any() and (contact == stance).mean() > 0.8


def test_stance_hysteresis_holds_through_noise():
    # A foot standing still whose speed flickers around the entry threshold stays in contact.
    keypoints = np.zeros((60, len(KEYPOINTS), 3))
    settings = replace(defaults(Stance), smooth_s=0.0)
    keypoints[:, 19, 0] = np.cumsum(np.where(np.arange(60) % 2, 0.3, 0.2)) / 30  # 0.2-0.3 m/s
    flicker = foot_contact(keypoints, 30.0, _flat_floor(), None, settings)[:, 0]
    assert flicker[1:-1].all()
    keypoints[30:, 19, 0] += np.arange(30) * 0.02  # then off at 0.6+ m/s
    assert not foot_contact(keypoints, 30.0, _flat_floor(), None, settings)[32:, 0].any()


def test_stance_holds_the_slowing_before_a_contact_as_the_speeding_up_after_it():
    # A heel slowing from 0.6 m/s to rest into its strike, still, then speeding up to leave: the
    # contact starts where it slowed below speed_off, as it ends where it passes speed_off again.
    speed = np.r_[np.linspace(0.6, 0.0, 13), np.zeros(20), np.linspace(0.0, 0.6, 13)]
    keypoints = np.zeros((len(speed), len(KEYPOINTS), 3))
    keypoints[:, 19, 0] = np.cumsum(speed) / 30
    settings = replace(defaults(Stance), smooth_s=0.0)
    contact = foot_contact(keypoints, 30.0, _flat_floor(), None, settings)[:, 0]
    slow = np.gradient(keypoints[:, 19, 0]) * 30 < settings.speed_off
    assert contact.any() and np.array_equal(contact, slow)
    assert contact[: np.argmax(speed < settings.speed_on)].any()  # before the first frame below speed_on


def test_fit_stops_on_convergence_and_logs_progress(truth, caplog):
    model, coco, _, _, _ = truth
    short = coco[:20]
    caplog.set_level(logging.INFO, logger="capture4d")
    result = fit(
        model,
        short,
        np.ones(short.shape[:2]),
        np.zeros((0, len(short), len(KEYPOINTS), 3)),
        np.zeros((0, len(short), 3, 4)),
        _flat_floor(),
        30.0,
        replace(defaults(FitWeights), reprojection=0.0),
        iterations=(20, 200),
        tolerance=1e-2,
    )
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
    posed = model.pose(
        {
            "global_orient": rng.normal(0, 1, (50, 3)),
            "body_pose": body_pose,
            "betas": np.zeros(10),
            "transl": np.zeros((50, 3)),
        }
    )["vertices"]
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
        "import os, torch, numpy, threadpoolctl\n"
        "from capture4d.logs import run_stage\n"
        f"run_stage({str(tmp_path / 'job.log')!r}, lambda: None)\n"
        "blas = {pool['internal_api']: pool['num_threads'] for pool in threadpoolctl.threadpool_info()}\n"
        "print(torch.get_num_threads(), torch.get_num_interop_threads(), os.environ['OMP_WAIT_POLICY'],"
        " os.environ['OPENBLAS_NUM_THREADS'], blas.get('openblas'))\n"
    )
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, check=True)
    # numpy's own OpenBLAS pool too: _checkout sizes it before anything loads numpy
    assert out.stdout.split() == ["1", "1", "PASSIVE", "1", "1"]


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


def test_heartbeat_logs_while_a_call_runs_and_stops_after(caplog):
    import time

    caplog.set_level(logging.INFO, logger="capture4d")
    with heartbeat("scene mesh: decimating", every_s=0.05):
        time.sleep(0.3)  # a native call that releases the GIL, as MeshLab's filters do
    during = len(caplog.records)
    time.sleep(0.15)
    assert during >= 3 and len(caplog.records) == during  # none once the block is over
    assert caplog.records[0].getMessage().startswith("scene mesh: decimating: running (0.")


def _random_frames(model, frames, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.cat(
        [
            0.5 * torch.randn(frames, 3, generator=g, dtype=torch.float64),
            0.4 * torch.randn(frames, 69, generator=g, dtype=torch.float64),
            0.1 * torch.randn(frames, 3, generator=g, dtype=torch.float64) + torch.tensor([0, 0, 0.9]),
        ],
        1,
    )
    return x, 0.3 * torch.randn(10, generator=g, dtype=torch.float64)


def test_body_jacobians_match_autograd():
    # Every frame's joints and skinned vertices (pose correctives included) by its own parameters.
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    x, betas = _random_frames(model, 3)
    ids = torch.arange(0, len(model.v_template), 5)

    def points(params):
        out = model(params[:, :3], params[:, 3:72], betas, params[:, 72:], vertex_ids=ids)
        return torch.cat([out["joints"], out["vertices"]], 1)

    full = torch.autograd.functional.jacobian(points, x)  # (T, n, 3, T, 75)
    expected = torch.stack([full[t, :, :, t] for t in range(len(x))])
    state = model.kinematics(x[:, :3], x[:, 3:72], betas, ids)
    derivatives, carried = jacobian.frame_derivatives(state), jacobian.ancestry(model)
    joints = jacobian.joint_jacobian(state, derivatives, carried)
    frames = torch.arange(len(x)).repeat_interleave(len(ids))
    rows = torch.arange(len(ids)).repeat(len(x))
    vertices = jacobian.vertex_jacobian(model, state, derivatives, carried, frames, ids[rows], rows)
    torch.testing.assert_close(joints, expected[:, :24], rtol=0, atol=1e-12)
    torch.testing.assert_close(vertices.reshape(len(x), len(ids), 3, -1), expected[:, 24:], rtol=0, atol=1e-12)
    # ... and by the shape, the pose held
    by_shape = torch.autograd.functional.jacobian(
        lambda shape: torch.cat(
            [(out := model(x[:, :3], x[:, 3:72], shape, x[:, 72:], vertex_ids=ids))["joints"], out["vertices"]], 1
        ),
        betas,
    )
    d_joints, d_vertices = jacobian.shape_jacobian(model, state, carried, ids)
    torch.testing.assert_close(torch.cat([d_joints, d_vertices], 1), by_shape, rtol=0, atol=1e-12)


@pytest.mark.parametrize("band", [0, 1, 2])
def test_block_banded_solve_matches_a_dense_solve(band):
    g = torch.Generator().manual_seed(0)
    frames, params, shared = 7, 4, 3
    jac = torch.randn(frames * params + shared + 5, frames * params + shared, generator=g, dtype=torch.float64)
    for i in range(frames):  # rows of frame i touch frames i..i+band and the shared parameters
        jac[:, i * params : (i + 1) * params] *= (torch.arange(len(jac)) % frames >= i - band).to(torch.float64)[
            :, None
        ]
    dense = jac.T @ jac + torch.eye(len(jac.T), dtype=torch.float64)
    for i in range(frames):
        for j in range(frames):
            if abs(i - j) > band:
                dense[i * params : (i + 1) * params, j * params : (j + 1) * params] = 0
    grad = torch.randn(len(dense), generator=g, dtype=torch.float64)
    blocks = [
        torch.stack(
            [dense[t * params : (t + 1) * params, (t + d) * params : (t + d + 1) * params] for t in range(frames - d)]
        )
        for d in range(band + 1)
    ]
    n = frames * params
    normal = NormalEquations(
        blocks, grad[:n].reshape(frames, params), dense[:n, n:].reshape(frames, params, shared), dense[n:, n:], grad[n:]
    )
    dx, d_shared, _ = solve(normal, 0.0)
    expected = -torch.linalg.solve(dense, grad)
    torch.testing.assert_close(torch.cat([dx.flatten(), d_shared]), expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("coeffs", [(-1.0, 1.0), (1.0, -2.0, 1.0)])
def test_stencil_rows_match_the_stacked_rows(coeffs):
    # add_stencil sums each frame's weights before its products: the same normal equations as
    # add with every residual group's Jacobians stacked frame by frame.
    g = torch.Generator().manual_seed(0)
    frames, points, params, shared = 9, 5, 4, 3
    jac = torch.randn(frames, points, params, generator=g, dtype=torch.float64)
    rows = frames - len(coeffs) + 1
    residual = torch.randn(rows, points, generator=g, dtype=torch.float64)
    weight = torch.rand(rows, points, generator=g, dtype=torch.float64)
    jac_shared = torch.randn(rows, points, shared, generator=g, dtype=torch.float64)
    stacked, stencil = (NormalEquations.zeros(frames, params, shared, 2, jac) for _ in range(2))
    stacked.add(
        torch.arange(rows),
        torch.stack([c * jac[a : a + rows] for a, c in enumerate(coeffs)]),
        residual,
        weight,
        jac_shared,
    )
    stencil.add_stencil(jac, coeffs, residual, weight, jac_shared)
    for name in ("grad", "cross", "shared", "grad_shared"):
        torch.testing.assert_close(getattr(stencil, name), getattr(stacked, name), rtol=1e-12, atol=1e-12)
    for mine, theirs in zip(stencil.blocks, stacked.blocks):
        torch.testing.assert_close(mine, theirs, rtol=1e-12, atol=1e-12)


def _small_problem(with_gmm: bool, frames: int = 10):
    """A fit problem with every term on: two views, a floor the soles reach, feet in contact,
    joint limits or a GMM."""
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    x, betas = _random_frames(model, frames)
    with torch.no_grad():
        out = model(x[:, :3] + 0.05, x[:, 3:72] + 0.05, 0 * betas, x[:, 72:] + 0.02)
        keypoints = model.keypoints(out["vertices"], out["joints"])
    g = torch.Generator().manual_seed(1)
    K = torch.tensor([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]], dtype=torch.float64)
    P = torch.stack(
        [
            K
            @ torch.cat(
                [torch.eye(3, dtype=torch.float64), torch.tensor([[0.2 * v], [-0.5], [4.0]], dtype=torch.float64)], 1
            )
            for v in range(2)
        ]
    )[:, None].expand(2, frames, 3, 4)
    pix = (P[:, :, None, :, :3] @ keypoints[None, ..., None])[..., 0] + P[:, :, None, :, 3]
    kp2 = torch.cat(
        [
            pix[..., :2] / pix[..., 2:] + 3 * torch.randn(2, frames, 23, 2, generator=g, dtype=torch.float64),
            torch.rand(2, frames, 23, 1, generator=g, dtype=torch.float64),
        ],
        -1,
    )
    floor = {
        "height": np.random.default_rng(0).uniform(0.85, 0.95, (40, 40)),
        "x": np.arange(40) * 0.1 - 2,
        "y": np.arange(40) * 0.1 - 2,
        "cell_m": 0.1,
        "floor_z": 0.0,
    }
    data = {
        "X": keypoints + 0.02 * torch.randn(keypoints.shape, generator=g, dtype=torch.float64),
        "w3": torch.rand(frames, 23, generator=g, dtype=torch.float64),
        "kp2": kp2,
        "P": P.contiguous(),
        "contact": torch.rand(frames, 4, generator=g) > 0.3,
    }
    gmm = (
        GMMPrior(
            np.random.default_rng(0).normal(0, 0.1, (3, 69)),
            np.stack([np.eye(69) * 0.5] * 3),
            np.array([0.2, 0.3, 0.5]),
        )
        if with_gmm
        else None
    )
    return (
        fit_module._SequenceProblem(model, data, floor, replace(defaults(FitWeights), velocity=1.0), gmm),
        x,
        betas,
        data,
    )


@pytest.mark.parametrize("with_gmm", [False, True])
def test_normal_equations_hold_the_loss_gradient(with_gmm):
    # Gauss-Newton's g = sum of w J^T r is half the loss's gradient, stage by stage, every term on.
    problem, x, betas, data = _small_problem(with_gmm)
    for stage in fit_module._stages((5, 10), "cpu"):
        params, shape = x.clone().requires_grad_(True), betas.clone().requires_grad_(True)
        out = problem.outputs(params, shape)
        loss = (
            problem.torso_loss(out["keypoints"])
            if stage.name == "stage_a"
            else sum(problem.terms(out, params, shape, stage).values())
        )
        grad_x, grad_shape = torch.autograd.grad(loss, [params, shape])
        hinges = problem.evaluate(stage, x, betas)[1]
        if stage.scene:
            assert hinges["ground"].any() and data["contact"].any()
        normal = fit_module._restricted(problem.normal_equations(stage, x, betas, hinges), stage.columns)
        torch.testing.assert_close(2 * normal.grad, grad_x[:, stage.columns], rtol=1e-9, atol=1e-12)
        if stage.shape:
            torch.testing.assert_close(2 * normal.grad_shared, grad_shape, rtol=1e-9, atol=1e-12)


def _fields(normal: NormalEquations) -> list[torch.Tensor]:
    return [*normal.blocks, normal.grad, normal.cross, normal.shared, normal.grad_shared]


def test_normal_equations_built_in_chunks_are_those_built_whole(monkeypatch):
    # Chunks of 3 frames (their temporal rows reaching into the next chunk) add up to one chunk's rows.
    problem, x, betas, _ = _small_problem(False, frames=11)
    for stage in fit_module._stages((5, 10), "cpu"):
        hinges = problem.evaluate(stage, x, betas)[1]
        built = []
        for chunk in (100, 3):
            monkeypatch.setattr(fit_module, "CHUNK_FRAMES", chunk)
            built.append(problem.normal_equations(stage, x, betas, hinges))
        for whole, chunked in zip(*map(_fields, built)):
            torch.testing.assert_close(chunked, whole, rtol=1e-12, atol=1e-12)


def test_crossed_hinges_enter_at_their_boundary():
    # A hinge a trial step crossed (not active at the linearisation point) adds curvature, no pull:
    # its rows are zero there, as the penalty is, and bound it from above along the step.
    problem, x, betas, _ = _small_problem(False)
    stage = fit_module._stages((5, 10), "cpu")[2]
    hinges = problem.evaluate(stage, x, betas)[1]
    normal = problem.normal_equations(stage, x, betas, hinges)
    above = ~hinges["ground"]  # sole vertices above the floor
    inside = (hinges["limits"] == 0) & (
        torch.rand(hinges["limits"].shape, generator=torch.Generator().manual_seed(0)) < 0.3
    )
    crossed = {"ground": above, "limits": inside.to(torch.int8)}
    assert above.any() and inside.any()
    more = normal.clone()
    problem.add_hinges(more, x, crossed)
    torch.testing.assert_close(more.grad, normal.grad, rtol=0, atol=0)
    pose = torch.diagonal(more.blocks[0] - normal.blocks[0], dim1=-2, dim2=-1)[:, 3:72]
    assert bool((pose[inside] > 0).all())
    assert float((more.blocks[0] - normal.blocks[0])[:, 72:, 72:].abs().max()) > 0  # the soles' rows
