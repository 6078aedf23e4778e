import cv2
import numpy as np
import pytest
import torch

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.body.soles import feet_centre, foot_vertex_sets, sole_points
from capture4d.demo.capture import sole_forward
from capture4d.demo.motion import demo_plan, solve_motion
from capture4d.demo.room import build_room
from capture4d.geometry import look_at, project
from capture4d.human import contact
from capture4d.io import InputError
from capture4d.scene import markers

K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])


@pytest.fixture(scope="module")
def performance():
    """The demo's whole script on the stand-in: starts on marker 0, ends on marker 1."""
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    betas = torch.zeros(10, dtype=torch.float64)
    rest = model.rest_joints(betas).numpy()
    shaped = (model.v_template + torch.einsum("vck,k->vc", model.shapedirs, betas)).numpy()
    room = build_room(0)
    plan = demo_plan(room, rest[7, 1] - shaped[:, 1].min(), sole_forward(model, betas))
    motion = solve_motion(plan, rest, 30.0)
    body = {k: motion[k] for k in ("global_orient", "body_pose", "transl")}
    body["betas"] = betas.numpy()
    return model, body, room


def test_sole_point_is_the_centre_of_the_flat_part_of_the_foot():
    foot = np.array([[0.0, 0, 0.00], [0.2, 0, 0.005], [0.1, 0.1, 0.01], [0.1, 0, 0.08]])
    points = sole_points(np.concatenate([foot, foot + [0, 1, 0]])[None], (np.arange(4), np.arange(4, 8)))
    np.testing.assert_allclose(points[0, 0], [0.1, 1 / 30, 0.0])
    np.testing.assert_allclose(points[0, 1], [0.1, 1 + 1 / 30, 0.0])


def test_the_demo_performer_starts_and_ends_on_the_markers(performance):
    model, body, room = performance
    vertices = model.pose({k: v[[0, -1]] if v.ndim > 1 else v for k, v in body.items()})["vertices"]
    centres = feet_centre(vertices, foot_vertex_sets(model.weights.numpy()))
    np.testing.assert_allclose(centres[0], room.markers[0], atol=0.01)
    np.testing.assert_allclose(centres[1], room.markers[1], atol=0.01)


def test_closed_form_recovers_a_known_transform_and_gradient_descent_agrees():
    rng = np.random.default_rng(1)
    points = rng.uniform(-3, 3, (4, 3))
    truth = contact.yaw_transform(0.3, np.array([0.4, -0.2, 0.05]))
    targets = contact.transform_points(truth, points)
    phi, shift = contact.fit_yaw_translation(points, targets)
    np.testing.assert_allclose(contact.yaw_transform(phi, shift), truth, atol=1e-12)
    phi_gd, shift_gd = contact.fit_yaw_translation_gd(points, targets)
    assert abs(phi_gd - 0.3) < 1e-4
    np.testing.assert_allclose(shift_gd, shift, atol=1e-4)


def test_closed_form_is_the_least_squares_minimum_with_noise():
    rng = np.random.default_rng(2)
    points = rng.uniform(-3, 3, (6, 3))
    targets = contact.transform_points(contact.yaw_transform(-0.5, np.array([1.0, 2, 0])), points)
    targets += rng.normal(0, 0.05, targets.shape)
    phi, shift = contact.fit_yaw_translation(points, targets)
    best = contact.rms_distance(contact.transform_points(contact.yaw_transform(phi, shift), points), targets)
    for dphi, dt in [(1e-3, 0), (-1e-3, 0), (0, 1e-3), (0, -1e-3)]:
        other = contact.yaw_transform(phi + dphi, shift + dt)
        assert contact.rms_distance(contact.transform_points(other, points), targets) > best


def test_contacts_close_together_fix_translation_only():
    points = np.array([[1.0, 2.0, 0.1], [1.1, 2.0, 0.1]])
    targets = points + [0.2, -0.1, -0.1]
    targets[1, 1] += 0.05  # a yaw would fit this better, but 10 cm apart it is noise
    phi, shift = contact.fit_yaw_translation(points, targets)
    assert phi == 0.0
    np.testing.assert_allclose(shift, [0.2, -0.075, -0.1])
    phi_gd, _ = contact.fit_yaw_translation_gd(points, targets)
    assert phi_gd == 0.0


def test_alignment_moves_body_and_cameras_without_changing_any_projection(performance):
    model, body, _ = performance
    frames = slice(0, 40)
    clip = {k: (v[frames] if v.ndim > 1 else v) for k, v in body.items()}
    posed = model.pose(clip)
    vertices, joints = posed["vertices"], posed["joints"]
    cameras = np.array([look_at(joints[i, 0] + [2.5 * np.cos(i / 10), 2.5 * np.sin(i / 10), 0.4], joints[i, 0])
                        for i in range(len(joints))])
    M = contact.yaw_transform(0.7, np.array([-0.3, 1.2, 0.04]))
    moved = dict(clip)
    rest_pelvis = model.rest_joints(torch.as_tensor(clip["betas"]))[0].numpy()
    moved["global_orient"], moved["transl"] = contact.transform_body(M, clip["global_orient"], clip["transl"],
                                                                     rest_pelvis)
    moved_vertices = model.pose(moved)["vertices"]
    np.testing.assert_allclose(moved_vertices, contact.transform_points(M, vertices), atol=1e-9)
    moved_cameras = contact.transform_cameras(M, cameras)
    worst = max(np.abs(project(moved_vertices[i], K, moved_cameras[i])[0] - project(vertices[i], K, cameras[i])[0]).max()
                for i in range(len(cameras)))
    assert worst < 1e-6
    # The paper's world-to-camera update, R_v' = R_v R_c^T and T_v' = T_v - R_v R_c^T T_c.
    w2c = np.linalg.inv(cameras[0])
    R_v, T_v, R_c, T_c = w2c[:3, :3], w2c[:3, 3], M[:3, :3], M[:3, 3]
    new_w2c = np.linalg.inv(moved_cameras[0])
    np.testing.assert_allclose(new_w2c[:3, :3], R_v @ R_c.T, atol=1e-12)
    np.testing.assert_allclose(new_w2c[:3, 3], T_v - R_v @ R_c.T @ T_c, atol=1e-12)


def test_a_known_misplacement_is_undone_onto_the_markers(performance):
    model, body, room = performance
    feet = foot_vertex_sets(model.weights.numpy())
    ends = {k: (v[[0, -1]] if v.ndim > 1 else v) for k, v in body.items()}
    error = contact.yaw_transform(np.radians(3), np.array([0.12, -0.08, 0.03]))
    rest_pelvis = model.rest_joints(torch.as_tensor(ends["betas"]))[0].numpy()
    shifted = dict(ends)
    shifted["global_orient"], shifted["transl"] = contact.transform_body(error, ends["global_orient"],
                                                                         ends["transl"], rest_pelvis)
    centres = feet_centre(model.pose(shifted)["vertices"], feet)
    targets = np.array([room.markers[0], room.markers[1]])
    assert contact.rms_distance(centres, targets) > 0.05
    phi, shift = contact.fit_yaw_translation(centres, targets)
    M = contact.yaw_transform(phi, shift)
    assert contact.rms_distance(contact.transform_points(M, centres), targets) < 0.01
    np.testing.assert_allclose(M @ error, np.eye(4), atol=0.01)


def test_contacts_resolve_markers_and_points_and_name_the_bad_field():
    found = {0: np.zeros(3), 1: np.ones(3)}
    resolved = contact.resolve_contacts([[0, 0], [9, [1.0, 2.0, 0.0]]], found, 10, "sheet (scene 'a', sequence 'b')")
    assert resolved[0]["marker"] == 0 and resolved[1]["marker"] is None
    np.testing.assert_allclose(resolved[1]["target"], [1, 2, 0])
    with pytest.raises(InputError, match=r"sequence 'b'\), field 'contacts\[1\]': marker 7 is neither"):
        contact.resolve_contacts([[0, 0], [5, 7]], found, 10, "sheet (scene 'a', sequence 'b')")
    with pytest.raises(InputError, match=r"contacts\[0\]'.*outside"):
        contact.resolve_contacts([[10, 0]], found, 10, "sheet")
    with pytest.raises(InputError, match=r"contacts\[0\]'.*expected"):
        contact.resolve_contacts([["x", 0]], found, 10, "sheet")


def test_contacts_are_proposed_where_the_performer_stands_on_a_marker(performance):
    model, body, room = performance
    vertices = model.pose(body)["vertices"]
    soles = sole_points(vertices, foot_vertex_sets(model.weights.numpy()))
    proposed = contact.propose_contacts(soles, room.markers, 30.0, still_speed_mps=0.05, near_m=0.3,
                                        min_still_s=0.3, window_s=2.0)
    last = len(soles) - 1
    assert [(p["where"], p["marker"]) for p in proposed] == [("start", 0), ("end", 1)]
    assert proposed[0]["frame"] == 0 and proposed[1]["frame"] == last
    assert all(p["distance_m"] < 0.01 for p in proposed)
    assert contact.propose_contacts(soles, {5: np.array([20.0, 20.0, 0.0])}, 30.0, 0.05, 0.3, 0.3, 2.0) == []


def _floor_view(marker_id: int, corners_world: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """A grey floor image with the marker warped to where its corners project."""
    rng = np.random.default_rng(marker_id)
    image = np.clip(rng.normal(128, 20, (480, 640)), 0, 255).astype(np.uint8)
    side = 120
    printed = np.pad(markers.marker_image(marker_id, side), side // 6, constant_values=255)
    pad = side // 6
    source = np.array([[pad, pad], [pad + side, pad], [pad + side, pad + side], [pad, pad + side]], np.float32)
    target = project(corners_world, K, c2w)[0].astype(np.float32)
    H = cv2.getPerspectiveTransform(source, target)
    warped = cv2.warpPerspective(printed, H, (640, 480), borderValue=0)
    mask = cv2.warpPerspective(np.full_like(printed, 255), H, (640, 480), borderValue=0) > 0
    image[mask] = warped[mask]
    return image


def test_floor_markers_are_detected_and_triangulated_in_the_world():
    centre, half = np.array([1.0, 2.0, 0.0]), 0.15
    # ArUco's corner order seen from above: top-left, top-right, bottom-right, bottom-left.
    corners = centre + np.array([[-half, half, 0], [half, half, 0], [half, -half, 0], [-half, -half, 0]])
    eyes = [centre + [2 * np.cos(a), 2 * np.sin(a), 1.5] for a in (-2.0, -1.4, -0.6)]
    views = []
    for eye in eyes:
        c2w = look_at(eye, centre)
        views.append((K, c2w, markers.detect(_floor_view(3, corners, c2w))))
    assert all(3 in found for _, _, found in views)
    # A fourth image whose detection is wrong (the marker pasted 20 cm away) is dropped.
    c2w = look_at(centre + [2, 0.5, 1.5], centre)
    views.append((K, c2w, markers.detect(_floor_view(3, corners + [0.2, 0, 0], c2w))))
    (found,) = markers.triangulate_markers(views, min_views=3, max_error_px=2.0)
    assert found["id"] == 3 and found["images"] == [0, 1, 2]
    np.testing.assert_allclose(found["position"], centre, atol=0.005)
    assert found["residual_px"] < 1.0 and abs(found["side_m"] - 2 * half) < 0.005
    assert markers.triangulate_markers(views[:2], min_views=3, max_error_px=2.0) == []
