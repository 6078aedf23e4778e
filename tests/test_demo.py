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
from capture4d.demo.sequence import UPRIGHT_TO_SENSOR, camera_paths, plan_views, phone_trajectory
from capture4d.geometry import look_at, rotation_angle_deg

FPS = 30.0


@pytest.fixture(scope="module")
def performance():
    return perform()


def perform():
    """The demo room and its performance: room, plan, motion, joints, feet."""
    room = build_room(0)
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    betas = torch.zeros(10, dtype=torch.float64)
    plan, motion = demo_motion(model, betas, room, FPS)
    out = model(
        *(torch.as_tensor(motion[k]) for k in ("global_orient", "body_pose")), betas, torch.as_tensor(motion["transl"])
    )
    return room, plan, motion, out["joints"].numpy(), model.feet(out["vertices"]).numpy()


def test_script_covers_the_issue_and_fits_in_15_s(performance):
    _, plan, motion, _, _ = performance
    labels = [label for _, _, label in plan.phases]
    assert labels[0] == "stand" and labels[-1] == "stand"
    for label in ("walk", "sit", "climb"):
        assert label in labels
    assert 8.0 <= len(motion["transl"]) / FPS <= 15.0


def test_feet_rest_on_the_floor_and_do_not_slide(performance):
    _, _, _, _, feet = performance
    assert feet[..., 2].min() > -0.005
    speed = np.linalg.norm(np.diff(feet[..., :2], axis=0), axis=-1) * FPS
    planted = feet[1:, :, 2] < 0.015  # contact points sit up to 1 cm above the sole
    assert np.median(speed[planted]) < 1e-6


def test_performer_sits_on_the_seat_and_stands_on_the_box(performance):
    room, plan, _, joints, feet = performance
    for start, end, label in plan.phases:
        middle = int((start + end) / 2 * FPS)
        if label == "sit":
            lo, hi = room.chair_seat
            assert np.all((joints[middle, 0, :2] > lo[:2]) & (joints[middle, 0, :2] < hi[:2]))
            assert 0.15 < joints[middle, 0, 2] - hi[2] < 0.3  # pelvis above the seat by hip joint + thigh
    top = room.step_box[1][2]
    assert np.any(np.all(np.abs(feet[:, :, 2] - top) < 0.01, axis=1)), "both feet on the box at some point"


def test_body_stays_out_of_the_furniture(performance):
    # The simulator replays this motion in this room: sitting, stepping up and turning by
    # the chair, no vertex of the body is more than a centimetre inside a box.
    room, _, motion, _, _ = performance
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    with torch.no_grad():
        vertices = model(
            *(torch.as_tensor(motion[k]) for k in ("global_orient", "body_pose")),
            torch.zeros(10, dtype=torch.float64),
            torch.as_tensor(motion["transl"]),
        )["vertices"].numpy()
    depth = np.zeros(len(vertices))
    for obj in room.objects:
        for lo, hi in obj.boxes:  # depth inside the box: distance to its nearest face
            inside = np.minimum(vertices - lo, hi - vertices).min(-1)
            depth = np.maximum(depth, inside.max(-1))
    assert depth.max() < 0.012
    assert np.percentile(depth, 95) < 0.002


def test_phones_are_60_to_120_degrees_apart_and_trajectories_are_in_their_own_world(performance):
    room, _, _, joints, _ = performance
    rng = np.random.default_rng(0)
    paths = camera_paths(joints[:, 0], FPS, room.size, rng)
    to_cam = [(p[:, :3, 3] - joints[:, 0])[:, :2] for p in paths]
    cos = (to_cam[0] * to_cam[1]).sum(1) / np.linalg.norm(to_cam[0], axis=1) / np.linalg.norm(to_cam[1], axis=1)
    angle = np.degrees(np.arccos(cos))
    assert angle.min() >= 60 and angle.max() <= 120
    views = plan_views(paths, rng)
    for view in views:
        phone = phone_trajectory(view)
        # Without drift the phone world is one rigid transform of the scene world; the drift
        # starts at nothing and does not grow while the operator stands still (the lead-in).
        np.testing.assert_allclose(np.linalg.inv(view.phone_from_scene @ view.drift) @ phone, view.c2w, atol=1e-9)
        np.testing.assert_allclose(
            view.drift[: view.lead_in], np.broadcast_to(np.eye(4), (view.lead_in, 4, 4)), atol=1e-12
        )
        travelled = np.linalg.norm(np.diff(view.c2w[:, :3, 3], axis=0), axis=1).sum()
        drifted_centre = (view.drift[-1] @ view.c2w[-1])[:3, 3] - view.c2w[-1, :3, 3]
        assert 0.003 * travelled < np.linalg.norm(drifted_centre) < 0.03 * travelled
        assert 0.01 < rotation_angle_deg(view.drift[-1, :3, :3], np.eye(3)) < 2.0
        # Sensor axes are the upright camera turned by 90 degrees about the optical axis.
        upright = view.c2w[view.lead_in] @ np.linalg.inv(UPRIGHT_TO_SENSOR)
        assert upright[2, 1] < -0.9  # the upright image's y (down) points down in the world


def test_vio_drift_turns_at_the_modelled_rates_per_metre():
    """A 60 m walk after standing still: heading and tilt change at the model's RMS rates per
    metre, each step's length is off by the translation fraction, standing still adds nothing."""
    from scipy.spatial.transform import Rotation

    from capture4d.demo.sequence import DriftModel, vio_drift

    walk = np.linspace(0, 60, 3000)
    still = np.zeros(40)
    x = np.concatenate([still, walk])
    c2w = np.array([look_at(np.array([p, 0.2 * np.sin(p), 1.4]), np.array([p, 3.0, 1.0])) for p in x])
    model = DriftModel()
    drift = vio_drift(c2w, model, np.random.default_rng(0))
    np.testing.assert_allclose(drift[:40], np.broadcast_to(np.eye(4), (40, 4, 4)), atol=1e-12)
    step = np.linalg.norm(np.diff(c2w[:, :3, 3], axis=0), axis=1)[40:]
    turn = Rotation.from_matrix(drift[41:, :3, :3] @ np.swapaxes(drift[40:-1, :3, :3], 1, 2)).as_rotvec()
    rate = np.degrees(turn) / step[:, None]
    rms = np.sqrt((rate**2).mean(0))
    assert rms[2] == pytest.approx(model.heading_deg_per_m, rel=0.4)
    assert rms[:2] == pytest.approx([model.tilt_deg_per_m] * 2, rel=0.4)
    moved = (drift @ c2w)[:, :3, 3]
    intended = np.einsum("nij,nj->ni", drift[40:-1, :3, :3], np.diff(c2w[:, :3, 3], axis=0)[40:])
    off = np.linalg.norm(np.diff(moved, axis=0)[40:] - intended, axis=1) / step
    np.testing.assert_allclose(off, model.translation, rtol=1e-6)


@pytest.mark.parametrize("variant", [1, 2])
def test_other_sequences_of_a_demo_dataset_go_marker_to_marker_around_the_furniture(variant):
    from capture4d.demo.motion import VARIANTS

    room = build_room(variant, variant=variant)  # a larger room, the second marker further east
    assert room.size[0] == 6.0 + 0.5 * variant and room.markers[1][0] == 4.0 + 0.25 * variant
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    betas = torch.zeros(10, dtype=torch.float64)
    plan, motion = demo_motion(model, betas, room, FPS, variant)
    first, activities, last = VARIANTS[variant]
    assert plan.contact_markers == (first, last)
    labels = {label for _, _, label in plan.phases}
    assert ("sit" in labels) == ("sit" in activities) and ("climb" in labels) == ("climb" in activities)
    with torch.no_grad():
        out = model(
            *(torch.as_tensor(motion[k]) for k in ("global_orient", "body_pose")),
            betas,
            torch.as_tensor(motion["transl"]),
        )
    feet = model.feet(out["vertices"]).numpy()
    for frame, marker in ((0, first), (-1, last)):  # the feet's contact point stands on the marker
        assert np.linalg.norm(feet[frame].mean(0)[:2] - room.markers[marker][:2]) < 0.05
    vertices = out["vertices"].numpy()
    depth = np.zeros(len(vertices))
    for obj in room.objects:
        for lo, hi in obj.boxes:
            depth = np.maximum(depth, np.minimum(vertices - lo, hi - vertices).min(-1).max(-1))
    assert depth.max() < 0.012


@pytest.fixture(scope="module")
def filmed(performance):
    return film(performance)


def film(performance):
    """A few of the demo's frames as the phones film them: the room and the render jobs."""
    from capture4d.body.standin import build_standin
    from capture4d.demo.look import Look
    from capture4d.demo.sequence import SENSOR_SIZE, sensor_K

    room, _, motion, joints, _ = performance
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    frames = [0, 120, 300]
    with torch.no_grad():
        out = model(
            *(torch.as_tensor(motion[k][frames]) for k in ("global_orient", "body_pose")),
            torch.zeros(10, dtype=torch.float64),
            torch.as_tensor(motion["transl"][frames]),
        )
    standin = build_standin()
    look = Look(
        standin["v_template"], standin["weights"], standin["f"], standin["v_template"][standin["coco_face_vertices"]]
    )
    paths = camera_paths(joints[:, 0], FPS, room.size, np.random.default_rng(0))
    jobs = [
        (
            sensor_K(),
            paths[k][f] @ UPRIGHT_TO_SENSOR,
            *SENSOR_SIZE,
            (out["vertices"][i].numpy(), model.data.faces, look),
        )
        for i, f in enumerate(frames)
        for k in range(2)
    ]
    return room, jobs


# In a fresh process on one OpenMP thread, as scripts/demo_capture.py runs the capture: a
# process that has started OpenMP's thread pool (this one has) cannot fork render workers, whose
# first ray cast would hang.
POOLED_FRAMES = """
import sys
from capture4d.logs import limit_threads
limit_threads(1)
sys.path.insert(0, sys.argv[1])
import numpy as np
import test_demo
from capture4d.demo.render import Renderer, RenderPool
room, jobs = test_demo.film(test_demo.perform())
renderer = Renderer(room)
with RenderPool(renderer, 2) as pool:
    pooled = list(pool.frames(jobs))
alone = list(renderer.frames(jobs))
assert all(frame.person.sum() > 500 for frame in alone), "the performer is not in view"
for a, b in zip(alone, pooled, strict=True):
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth, b.depth), "a pooled frame differs"
    assert np.array_equal(a.person, b.person), "a pooled person mask differs"
"""


def test_render_workers_give_the_renderers_own_frames():
    tests = Path(__file__).parent
    run = subprocess.run(
        [sys.executable, "-c", POOLED_FRAMES, str(tests)],
        cwd=tests.parent,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr[-3000:]


def test_room_shading_by_face_axis_is_the_general_shading(filmed):
    from capture4d.demo.render import Renderer, _shade

    room, jobs = filmed
    renderer = Renderer(room)
    for K, c2w, width, height, body in jobs:
        rays, hit = renderer._cast(K, c2w, width, height, body)
        geometry, normals = hit["geometry_ids"].numpy().reshape(-1), hit["primitive_normals"].numpy().reshape(-1, 3)
        seen = geometry < len(renderer.meshes)
        triangle = renderer.triangles.index(geometry, hit["primitive_ids"].numpy().reshape(-1))
        fast = renderer.triangles.shade(triangle, normals, rays)
        assert np.array_equal(fast[seen], _shade(normals, rays[:, 3:])[seen])  # bit for bit, as the images
