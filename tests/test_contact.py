import cv2
import numpy as np
import pytest
import torch

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.body.soles import contact_point, foot_points
from capture4d.demo.capture import sole_forward
from capture4d.demo.motion import demo_plan, solve_motion
from capture4d.demo.room import build_room
from capture4d.geometry import look_at, project, scan_reprojection_px
from capture4d.human import contact
from capture4d.io import InputError
from capture4d.scene import markers
from capture4d.settings import AlignContact, defaults

CONTACT = defaults(AlignContact)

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


def _stance(centre, yaw=0.0, half_width=0.1, half_length=0.09, lift=(0.0, 0.0)):
    """Heels and big toes (4, 3) of a performer standing with the feet's centre at ``centre``."""
    forward, left = np.array([np.cos(yaw), np.sin(yaw), 0]), np.array([-np.sin(yaw), np.cos(yaw), 0])
    feet = []
    for side, up in zip((1, -1), lift):
        foot = np.asarray(centre, float) + side * half_width * left
        feet += [foot - half_length * forward + [0, 0, up], foot + half_length * forward]
    return np.array(feet)


def test_contact_point_is_between_heel_and_toe_at_the_lowest_of_both_feet():
    feet = _stance([1.0, 2.0, 0.0], yaw=0.5, lift=(0.04, 0.0))  # the left heel raised 4 cm
    points = foot_points(feet)
    left = np.array([1.0, 2.0, 0.0]) + 0.1 * np.array([-np.sin(0.5), np.cos(0.5), 0])
    np.testing.assert_allclose(points[0], left)  # the raised heel: the toe is its lowest point
    np.testing.assert_allclose(contact_point(feet), [1.0, 2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(contact_point(feet, "left"), left)
    np.testing.assert_allclose(contact_point(feet[None].repeat(3, 0), "right")[2], 2 * np.array([1.0, 2.0, 0.0]) - left)


def test_the_demo_performer_starts_and_ends_on_the_markers(performance):
    model, body, room = performance
    vertices = model.pose({k: v[[0, -1]] if v.ndim > 1 else v for k, v in body.items()})["vertices"]
    centres = contact_point(model.feet(torch.as_tensor(vertices)).numpy())
    np.testing.assert_allclose(centres[0], room.markers[0], atol=0.01)
    np.testing.assert_allclose(centres[1], room.markers[1], atol=0.01)


def test_closed_form_recovers_a_known_transform_and_gradient_descent_agrees():
    rng = np.random.default_rng(1)
    points = rng.uniform(-3, 3, (4, 3))
    truth = contact.yaw_transform(0.3, np.array([0.4, -0.2, 0.05]))
    targets = contact.transform_points(truth, points)
    phi, shift = contact.contact_transform(points, targets)
    np.testing.assert_allclose(contact.yaw_transform(phi, shift), truth, atol=1e-12)
    phi_gd, shift_gd = contact.contact_transform_gd(points, targets)
    assert abs(phi_gd - 0.3) < 1e-4
    np.testing.assert_allclose(shift_gd, shift, atol=1e-4)


def test_closed_form_is_the_least_squares_minimum_with_noise():
    rng = np.random.default_rng(2)
    points = rng.uniform(-3, 3, (6, 3))
    targets = contact.transform_points(contact.yaw_transform(-0.5, np.array([1.0, 2, 0])), points)
    targets += rng.normal(0, 0.05, targets.shape)
    phi, shift = contact.contact_transform(points, targets)
    best = contact.rms_distance(contact.transform_points(contact.yaw_transform(phi, shift), points), targets)
    for dphi, dt in [(1e-3, 0), (-1e-3, 0), (0, 1e-3), (0, -1e-3)]:
        other = contact.yaw_transform(phi + dphi, shift + dt)
        assert contact.rms_distance(contact.transform_points(other, points), targets) > best


def test_contacts_close_together_fix_translation_only():
    points = np.array([[1.0, 2.0, 0.1], [1.1, 2.0, 0.1]])
    targets = points + [0.2, -0.1, -0.1]
    targets[1, 1] += 0.05  # a yaw would fit this better, but 10 cm apart it is noise
    phi, shift = contact.contact_transform(points, targets)
    assert phi == 0.0
    np.testing.assert_allclose(shift, [0.2, -0.075, -0.1])
    phi_gd, _ = contact.contact_transform_gd(points, targets)
    assert phi_gd == 0.0


def test_alignment_moves_body_and_cameras_without_changing_any_projection(performance):
    model, body, _ = performance
    frames = slice(0, 40)
    clip = {k: (v[frames] if v.ndim > 1 else v) for k, v in body.items()}
    posed = model.pose(clip)
    vertices, joints = posed["vertices"], posed["joints"]
    cameras = np.array(
        [
            look_at(joints[i, 0] + [2.5 * np.cos(i / 10), 2.5 * np.sin(i / 10), 0.4], joints[i, 0])
            for i in range(len(joints))
        ]
    )
    M = contact.yaw_transform(0.7, np.array([-0.3, 1.2, 0.04]))
    moved = dict(clip)
    rest_pelvis = model.rest_joints(torch.as_tensor(clip["betas"]))[0].numpy()
    moved["global_orient"], moved["transl"] = contact.transform_body(
        M, clip["global_orient"], clip["transl"], rest_pelvis
    )
    moved_vertices = model.pose(moved)["vertices"]
    np.testing.assert_allclose(moved_vertices, contact.transform_points(M, vertices), atol=1e-9)
    moved_cameras = contact.transform_cameras(M, cameras)
    worst = max(
        np.abs(project(moved_vertices[i], K, moved_cameras[i])[0] - project(vertices[i], K, cameras[i])[0]).max()
        for i in range(len(cameras))
    )
    assert worst < 1e-6
    # The paper's world-to-camera update, R_v' = R_v R_c^T and T_v' = T_v - R_v R_c^T T_c.
    w2c = np.linalg.inv(cameras[0])
    R_v, T_v, R_c, T_c = w2c[:3, :3], w2c[:3, 3], M[:3, :3], M[:3, 3]
    new_w2c = np.linalg.inv(moved_cameras[0])
    np.testing.assert_allclose(new_w2c[:3, :3], R_v @ R_c.T, atol=1e-12)
    np.testing.assert_allclose(new_w2c[:3, 3], T_v - R_v @ R_c.T @ T_c, atol=1e-12)


def test_a_known_misplacement_is_undone_onto_the_markers(performance):
    model, body, room = performance
    ends = {k: (v[[0, -1]] if v.ndim > 1 else v) for k, v in body.items()}
    error = contact.yaw_transform(np.radians(3), np.array([0.12, -0.08, 0.03]))
    rest_pelvis = model.rest_joints(torch.as_tensor(ends["betas"]))[0].numpy()
    shifted = dict(ends)
    shifted["global_orient"], shifted["transl"] = contact.transform_body(
        error, ends["global_orient"], ends["transl"], rest_pelvis
    )
    feet = model.feet(torch.as_tensor(model.pose(shifted)["vertices"])).numpy()
    contacts = contact.resolve_contacts([{"frame": 0, "marker": 0}, {"frame": 1, "marker": 1}], room.markers, 2, "s")
    M, decision = contact.decide_alignment(feet, contacts, "closed_form", 0.03, 0.03, None, CONTACT.scan_gate_px)
    assert decision["status"] == "aligned" and decision["residual_before_m"] > 0.05
    assert decision["residual_after_m"] < 0.01
    assert all(c["distance_after_m"] < 0.01 and c["foot"] == "both" for c in decision["contacts"])
    np.testing.assert_allclose(M @ error, np.eye(4), atol=0.01)


def _scan_check(true_c2w: np.ndarray, registered_c2w: np.ndarray):
    """A view that matched 200 scan points per frame with the true cameras, registered as ``registered_c2w``."""
    rng = np.random.default_rng(3)
    points3D = rng.uniform([-2, 2, 0], [6, 6, 2.5], (len(true_c2w) * 200, 3))
    point_frame = np.repeat(np.arange(len(true_c2w)), 200)
    points2D = np.concatenate([project(points3D[point_frame == f], K, c2w)[0] for f, c2w in enumerate(true_c2w)])
    return lambda M: scan_reprojection_px(
        contact.transform_cameras(M, registered_c2w), K, point_frame, points2D, points3D
    )


def test_the_scan_decides_whether_the_feet_or_the_cameras_are_off():
    # Both feet 5 cm beside markers 0 and 1 (a fit's feet, or a stance), seen by well-registered cameras.
    contacts = contact.resolve_contacts([{"frame": 0, "marker": 0}, {"frame": 1, "marker": 1}], MARKERS, 2, "s")
    off = np.array([0.05, 0.0, 0.0])
    feet = np.array([_stance(MARKERS[0] + off), _stance(MARKERS[1] + off)])
    true_c2w = np.stack([look_at(np.array([1.0, -3.0, 1.5]), np.array([1.5, 2.0, 0.8]))] * 2)
    M, decision = contact.decide_alignment(
        feet, contacts, "closed_form", 0.03, 0.03, _scan_check(true_c2w, true_c2w), CONTACT.scan_gate_px
    )
    assert decision["status"] == "scan_disagrees" and np.array_equal(M, np.eye(4))
    assert decision["scan_px_before"] < 1e-6 and decision["scan_px_after"] > 3
    said = contact.explain_kept(decision, 0.03, 0.03, 2.0)
    assert "the feet, not the cameras, are off" in said and "contact 0 0.050 m from its target" in said
    # The same 5 cm in the registration (body and cameras off together): moving them agrees with the scan.
    error = contact.yaw_transform(0.0, off)
    M, decision = contact.decide_alignment(
        feet, contacts, "closed_form", 0.03, 0.03, _scan_check(true_c2w, error @ true_c2w), CONTACT.scan_gate_px
    )
    assert decision["status"] == "aligned" and decision["scan_px_after"] < 1e-6 < decision["scan_px_before"]
    np.testing.assert_allclose(M @ error, np.eye(4), atol=1e-9)


MARKERS = {0: np.array([0.0, 0.0, 0.0]), 1: np.array([3.0, 1.0, 0.0]), 2: np.array([0.5, 3.0, 0.0])}


def test_a_refused_alignment_names_the_contact_and_the_foot_that_would_match():
    # Both feet around markers 0 and 2; on marker 1 only the left foot stands (the centre 10 cm off).
    along = (MARKERS[1] - MARKERS[0]) / np.linalg.norm(MARKERS[1] - MARKERS[0])
    yaw = np.arctan2(along[1], along[0]) + np.pi / 2  # facing across: the left foot lies along -along
    feet = np.array([_stance(MARKERS[0], yaw), _stance(MARKERS[1] + 0.1 * along, yaw), _stance(MARKERS[2])])
    contacts = contact.resolve_contacts([{"frame": i, "marker": i} for i in range(3)], MARKERS, 3, "s")
    M, decision = contact.decide_alignment(feet, contacts, "closed_form", 0.01, 0.03, None, CONTACT.scan_gate_px)
    assert decision["status"] == "rejected" and np.array_equal(M, np.eye(4))
    off = decision["contacts"][decision["off_contact"]]
    assert off["distance_after_m"] > 0.03
    assert decision["contacts"][1]["other_stances_m"]["left"] < 1e-9
    assert decision["off_contact"] == 1
    assert min(min(decision["contacts"][i]["other_stances_m"].values()) for i in (0, 2)) > 0.03
    assert decision["advice"].startswith("contact 1 (frame 1, marker 1, on both feet) is 0.0")
    assert "with contact 1 on the left foot it would match" in decision["advice"]
    # Said in the sheet, the same feet align exactly.
    contacts[1]["foot"] = "left"
    _, decision = contact.decide_alignment(feet, contacts, "closed_form", 0.01, 0.03, None, CONTACT.scan_gate_px)
    assert decision["status"] == "within_tolerance" and decision["residual_before_m"] < 1e-9
    # 30 cm off whichever foot: no stance matches, and the advice says so.
    feet[1] += 0.3 * along
    contacts[1]["foot"] = "both"
    _, decision = contact.decide_alignment(feet, contacts, "closed_form", 0.01, 0.03, None, CONTACT.scan_gate_px)
    assert decision["status"] == "rejected" and "no contact on another stance would match" in decision["advice"]


def test_contacts_resolve_markers_and_points_and_name_the_bad_field():
    found = {0: np.zeros(3), 1: np.ones(3)}
    resolved = contact.resolve_contacts(
        [{"frame": 0, "marker": 0}, {"frame": 9, "point": [1.0, 2.0, 0.0], "foot": "right"}],
        found,
        10,
        "sheet (scene 'a', sequence 'b')",
    )
    assert resolved[0]["marker"] == 0 and resolved[1]["marker"] is None
    assert resolved[0]["foot"] == "both" and resolved[1]["foot"] == "right"
    np.testing.assert_allclose(resolved[1]["target"], [1, 2, 0])
    with pytest.raises(InputError, match=r"sequence 'b'\), field 'contacts\[1\]': marker 7 is neither"):
        contact.resolve_contacts(
            [{"frame": 0, "marker": 0}, {"frame": 5, "marker": 7}], found, 10, "sheet (scene 'a', sequence 'b')"
        )
    with pytest.raises(InputError, match=r"contacts\[0\]'.*outside"):
        contact.resolve_contacts([{"frame": 10, "marker": 0}], found, 10, "sheet")


def test_contacts_are_proposed_where_the_performer_stands_on_a_marker(performance):
    model, body, room = performance
    feet = model.feet(torch.as_tensor(model.pose(body)["vertices"])).numpy()
    proposed = contact.propose_contacts(
        feet, room.markers, 30.0, still_speed_mps=0.05, near_m=0.3, min_still_s=0.3, window_s=2.0
    )
    last = len(feet) - 1
    assert [(p["where"], p["marker"], p["foot"]) for p in proposed] == [("start", 0, "both"), ("end", 1, "both")]
    assert proposed[0]["frame"] == 0 and proposed[1]["frame"] == last
    assert all(p["distance_m"] < 0.01 for p in proposed)
    assert contact.propose_contacts(feet, {5: np.array([20.0, 20.0, 0.0])}, 30.0, 0.05, 0.3, 0.3, 2.0) == []


def test_the_proposal_says_which_foot_is_on_the_marker():
    # 1 s standing with the right foot on marker 1 while the left swings; then both feet on marker 0.
    t = np.arange(30) / 30.0
    swing = np.array([_stance(MARKERS[1] + [0, 0.1, 0]) for _ in t])
    swing[:, :2] += np.stack([0.3 * np.sin(2 * np.pi * t), np.zeros_like(t), 0.05 * np.ones_like(t)], 1)[:, None]
    still = np.array([_stance(MARKERS[0]) for _ in t])
    proposed = contact.propose_contacts(
        np.concatenate([swing, still]), MARKERS, 30.0, still_speed_mps=0.05, near_m=0.3, min_still_s=0.3, window_s=1.0
    )
    assert [(p["where"], p["marker"], p["foot"]) for p in proposed] == [("start", 1, "right"), ("end", 0, "both")]
    assert proposed[0]["distance_m"] < 1e-9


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
