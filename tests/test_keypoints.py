import numpy as np
import pytest
import torch

from capture4d.body.skeleton import KEYPOINT_FLIP, KEYPOINTS
from capture4d.geometry import look_at, project
from capture4d.keypoints.mediapipe_pose import BLAZEPOSE_TO_KEYPOINTS, detect, pck
from capture4d.keypoints.simulated import NoiseModel, simulate

# Positions checked by eye once on scikit-image's bundled photos (x, y in pixels).
ASTRONAUT = {0: (223, 128), 1: (249, 112), 2: (205, 103), 5: (306, 257), 6: (113, 240)}
CAMERAMAN = {0: (247, 170), 4: (203, 143), 6: (105, 182)}


@pytest.mark.parametrize("name, expected", [("astronaut", ASTRONAUT), ("camera", CAMERAMAN)])
def test_blazepose_finds_the_landmarks_on_real_photos(name, expected):
    from skimage import data

    image = getattr(data, name)()
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    keypoints, boxes, masks = detect([image], video=False)
    for index, (x, y) in expected.items():
        assert np.hypot(keypoints[0, index, 0] - x, keypoints[0, index, 1] - y) < 15, index
        assert keypoints[0, index, 2] > 0.9
        assert masks[0, y, x], f"keypoint {index} outside the person mask"
    assert 0.1 < masks[0].mean() < 0.8 and not masks[0, :20, -20:].any()  # the top right corner is background
    x0, y0, x1, y1 = boxes[0]
    assert x0 < min(x for x, _ in expected.values()) and x1 > max(x for x, _ in expected.values())


def test_blazepose_reports_nobody_in_an_empty_picture():
    keypoints, boxes, masks = detect([np.full((240, 320, 3), 128, np.uint8)] * 2)
    assert not keypoints.any() and not boxes.any() and not masks.any()


def test_landmark_map_keeps_left_and_right():
    blaze_flip = {0: 0, 2: 5, 5: 2, 7: 8, 8: 7}
    blaze_flip.update({i: i + 1 for i in range(11, 33, 2)})
    blaze_flip.update({i + 1: i for i in range(11, 33, 2)})
    blaze_flip[None] = None
    assert len(BLAZEPOSE_TO_KEYPOINTS) == len(KEYPOINTS)
    for k, blaze in enumerate(BLAZEPOSE_TO_KEYPOINTS):
        assert BLAZEPOSE_TO_KEYPOINTS[KEYPOINT_FLIP[k]] == blaze_flip[blaze]


def test_pck():
    truth = np.array([[0, 0, 2], [10, 0, 2], [0, 0, 0]], float)
    pred = np.array([[1, 0, 1], [0, 0, 1], [50, 50, 1]], float)
    assert pck(pred, truth, truth[:, 2] > 0, size=100, alpha=0.05) == 0.5


def _box_scene():
    from capture4d.demo.room import _box

    return _box((3.0, -1.0, 0.0), (3.2, 1.0, 0.5))  # a low wall in front of the legs


def test_simulated_detector_noise_dropouts_and_occlusion():
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    frames = 200
    c2w = np.tile(look_at(np.array([0.0, 0.0, 1.0]), np.array([5.0, 0.0, 1.0])), (frames, 1, 1))
    rng = np.random.default_rng(0)
    n = len(KEYPOINTS)
    line = np.stack([np.full(n, 5.0), np.linspace(-0.4, 0.4, n), np.linspace(0.1, 1.7, n)], 1)
    points = np.tile(line, (frames, 1, 1))
    body = np.zeros((frames, 3, 3)) + np.array([[9.0, 9.0, 9.0]])  # far away, hides nothing
    scene_v, scene_f = _box_scene()
    clean, _ = simulate(
        points,
        body,
        np.array([[0, 1, 2]]),
        scene_v,
        scene_f,
        K,
        c2w,
        (640, 480),
        NoiseModel(sigma_px=0.0, dropout=0.0, swap_frames=0.0, occluded_sigma_scale=1.0),
        rng,
    )
    pix, _ = project(points[0], K, c2w[0])
    np.testing.assert_allclose(clean[0, :, :2], pix)
    hidden = 1 + (points[0, :, 2] - 1) * 3.2 / 5 < 0.5  # the ray leaves the wall (x = 3.2) below its top
    assert clean[:, hidden, 2].max() <= 0.35 and clean[:, ~hidden, 2].min() >= 0.75
    noisy, _ = simulate(
        points,
        body,
        np.array([[0, 1, 2]]),
        scene_v,
        scene_f,
        K,
        c2w,
        (640, 480),
        NoiseModel(sigma_px=3.0, dropout=0.05, swap_frames=0.0, occluded_sigma_scale=1.0),
        rng,
    )
    present = noisy[..., 2] > 0
    assert 0.02 < 1 - present.mean() < 0.08
    error = np.linalg.norm(noisy[..., :2] - clean[..., :2], axis=-1)[present]
    assert np.sqrt((error**2).mean() / 2) == pytest.approx(3.0, rel=0.1)


def _person(rng, shift=(0.0, 0.0), conf=0.8):
    """A plausible 2D person (KEYPOINTS layout): shoulders above hips, the face above the shoulders."""
    layout = {
        "nose": (0, -60),
        "left_eye": (5, -65),
        "right_eye": (-5, -65),
        "left_ear": (10, -62),
        "right_ear": (-10, -62),
        "left_shoulder": (20, -40),
        "right_shoulder": (-20, -40),
        "left_elbow": (25, -15),
        "right_elbow": (-25, -15),
        "left_wrist": (27, 8),
        "right_wrist": (-27, 8),
        "left_hip": (12, 10),
        "right_hip": (-12, 10),
        "left_knee": (13, 50),
        "right_knee": (-13, 50),
        "left_ankle": (14, 90),
        "right_ankle": (-14, 90),
        "left_big_toe": (18, 100),
        "left_small_toe": (22, 99),
        "left_heel": (12, 96),
        "right_big_toe": (-18, 100),
        "right_small_toe": (-22, 99),
        "right_heel": (-12, 96),
    }
    points = np.array([layout[name] for name in KEYPOINTS], float) * 2 + [300 + shift[0], 400 + shift[1]]
    points += rng.normal(0, 1.0, points.shape)
    return np.concatenate([points, np.full((len(KEYPOINTS), 1), conf)], 1)


def _in_layout(person, layout):
    """A KEYPOINTS-layout person written in another layout's order (its extra points filled plausibly)."""
    from capture4d.keypoints.imported import LAYOUTS

    count, index = LAYOUTS[layout]
    out = np.zeros((count, 3))
    for k, i in enumerate(index):
        if i is not None:
            out[i] = person[k]
    shoulders, hips = person[[5, 6]].mean(0), person[[11, 12]].mean(0)
    extra = {
        "body_25": {1: shoulders, 8: hips},
        "body_25b": {17: shoulders, 18: person[0] + [0, -20, 0]},
        "coco_18": {1: shoulders},
        "halpe_26": {17: person[0] + [0, -20, 0], 18: shoulders, 19: hips},
    }
    for i, value in extra.get(layout, {}).items():
        out[i] = value
    if count == 133:
        out[23:, :2], out[23:, 2] = person[0, :2], 0.5  # face and hands
    return out


def _write_frames(folder, frames, name="cam01.{:04d}.json"):
    import json

    folder.mkdir(parents=True, exist_ok=True)
    for number, people in frames.items():
        entries = [p if isinstance(p, dict) else {"pose_keypoints_2d": p.ravel().tolist()} for p in people]
        (folder / name.format(number)).write_text(json.dumps({"version": 1.3, "people": entries}))


@pytest.mark.parametrize("layout", ["body_25", "body_25b", "coco_18", "coco_17", "halpe_26", "wholebody_133"])
def test_import_openpose_style_layouts(tmp_path, layout):
    from capture4d.keypoints.imported import LAYOUTS, read_imported

    rng = np.random.default_rng(0)
    people = [_person(rng, (3.0 * f, 0)) for f in range(3)]
    _write_frames(
        tmp_path / "keypoints",
        {f: [_in_layout(p, layout)] for f, p in enumerate(people)},
        "take_{:012d}_keypoints.json",
    )
    chosen = layout if LAYOUTS[layout][0] == 25 else "auto"  # auto only where the count tells
    keypoints = read_imported(tmp_path, "s", "q", layout=chosen)
    assert keypoints.shape == (3, 23, 3)
    present = np.array([i is not None for i in LAYOUTS[layout][1]])
    np.testing.assert_allclose(keypoints[:, present], np.stack(people)[:, present])
    assert not keypoints[:, ~present].any()  # feet a layout lacks are missing, not guessed


def test_import_refuses_25_points_of_unknown_or_wrong_layout(tmp_path):
    from capture4d.io import InputError
    from capture4d.keypoints.imported import read_imported

    rng = np.random.default_rng(1)
    people = [_person(rng) for _ in range(4)]
    _write_frames(tmp_path / "pose", {f: [_in_layout(p, "body_25b")] for f, p in enumerate(people)})
    with pytest.raises(
        InputError,
        match=r"25 keypoints per person could be body_25 or body_25b: set "
        r"keypoints.import_layout.*known layouts: body_25 \(25\), body_25b",
    ):
        read_imported(tmp_path, "s", "q")
    with pytest.raises(InputError, match=r"import_layout is 'body_25', but the points read as 'body_25b'"):
        read_imported(tmp_path, "s", "q", layout="body_25")
    np.testing.assert_allclose(read_imported(tmp_path, "s", "q", layout="body_25b"), np.stack(people))
    with pytest.raises(InputError, match=r"25 keypoints per person, but keypoints.import_layout is 'coco_17' \(17\)"):
        read_imported(tmp_path, "s", "q", layout="coco_17")
    _write_frames(tmp_path / "pose", {f: [_in_layout(p, "body_25")] for f, p in enumerate(people)})
    with pytest.raises(InputError, match=r"import_layout is 'body_25b', but the points read as 'body_25'"):
        read_imported(tmp_path, "s", "q", layout="body_25b")


def test_import_empty_or_missing_person_is_a_missing_frame(tmp_path):
    from capture4d.keypoints.imported import read_imported

    rng = np.random.default_rng(2)
    people = [_person(rng, (2.0 * f, 0)) for f in range(6)]
    frames = {f: [_in_layout(p, "coco_17")] for f, p in enumerate(people)}
    frames[1] = [{}]  # Pose2Sim writes {} for a person it did not find
    frames[2] = []  # nobody
    frames[3] = [{"pose_keypoints_2d": []}]
    del frames[4]  # no file for frame 4
    _write_frames(tmp_path / "keypoints", frames)
    keypoints = read_imported(tmp_path, "s", "q")
    assert keypoints.shape == (6, 23, 3)
    assert not keypoints[1:5].any()
    np.testing.assert_allclose(keypoints[[0, 5], :17], np.stack(people)[[0, 5], :17])


def test_import_keeps_one_performer_among_several_people(tmp_path):
    from capture4d.keypoints.imported import read_imported

    rng = np.random.default_rng(3)
    frames, performer = {}, []
    for f in range(8):
        me = _person(rng, (4.0 * f, 0), conf=0.6)
        other = _person(rng, (250.0, 0), conf=0.95)  # more confident, but only in the first three frames
        performer.append(me)
        people = [_in_layout(me, "coco_17")] + ([_in_layout(other, "coco_17")] if f < 3 else [])
        frames[f] = people[::-1] if f % 2 else people  # the detector's order changes between frames
    _write_frames(tmp_path / "keypoints", frames)
    keypoints = read_imported(tmp_path, "s", "q")
    np.testing.assert_allclose(keypoints[:, :17], np.stack(performer)[:, :17])
    # Pose2Sim's pose-associated files keep each person at one index: pick it from the config.
    associated = {
        f: [{}, _in_layout(p, "coco_17")] if f == 2 else [_in_layout(_person(rng), "coco_17"), _in_layout(p, "coco_17")]
        for f, p in enumerate(performer)
    }
    _write_frames(tmp_path / "pose-associated" / "cam02_json", associated, "cam02.{:04d}.json")
    keypoints = read_imported(tmp_path, "s", "q", person=1)  # pose-associated/ wins over keypoints/
    np.testing.assert_allclose(keypoints[:, :17], np.stack(performer)[:, :17])
    assert not read_imported(tmp_path, "s", "q", person=0)[2].any()  # {}: person 0 missing in frame 2


def test_import_pose2sim_folder_with_several_cameras_is_refused(tmp_path):
    from capture4d.io import InputError
    from capture4d.keypoints.imported import keypoint_files

    rng = np.random.default_rng(4)
    for cam in ("cam01_json", "cam02_json"):
        _write_frames(tmp_path / "pose" / cam, {0: [_in_layout(_person(rng), "coco_17")]})
    with pytest.raises(
        InputError, match=r"pose \(here\): 2 camera folders \(cam01_json, cam02_json\); keep this view's one"
    ):
        keypoint_files(tmp_path, "here")
    _write_frames(tmp_path / "pose" / "cam01_json", {0: [_in_layout(_person(rng), "coco_17")]}, "a.json")
    with pytest.raises(InputError, match="neither|no frame number"):
        from capture4d.keypoints.imported import read_openpose

        read_openpose([tmp_path / "pose" / "cam01_json" / "a.json"], "here")


def test_import_coco_file_and_bad_files(tmp_path):
    import json

    from capture4d.io import InputError
    from capture4d.keypoints.imported import read_imported

    values = np.tile([10.0, 20.0, 2.0], 17)
    data = {
        "images": [{"id": 7, "file_name": "b.jpg"}, {"id": 3, "file_name": "a.jpg"}],
        "annotations": [{"image_id": 7, "keypoints": values.tolist(), "score": 0.8}],
    }
    (tmp_path / "keypoints.json").write_text(json.dumps(data))
    keypoints = read_imported(tmp_path, "s", "q")
    assert keypoints.shape == (2, 23, 3)
    assert not keypoints[0].any() and keypoints[1, 0, 2] == pytest.approx(0.8)  # a.jpg comes first
    assert not keypoints[1, 17:].any()  # COCO-17 alone: the feet are missing
    data["annotations"][0]["foot_kpts"] = np.tile([30.0, 40.0, 2.0], 6).tolist()  # COCO-WholeBody's feet
    (tmp_path / "keypoints.json").write_text(json.dumps(data))
    np.testing.assert_allclose(read_imported(tmp_path, "s", "q")[1, 17:], np.tile([30.0, 40.0, 0.8], (6, 1)))
    del data["annotations"][0]["foot_kpts"]
    data["annotations"][0]["keypoints"] = np.tile([50.0, 60.0, 2.0], 133).tolist()  # a whole-body detector's
    (tmp_path / "keypoints.json").write_text(json.dumps(data))
    np.testing.assert_allclose(read_imported(tmp_path, "s", "q")[1], np.tile([50.0, 60.0, 0.8], (23, 1)))
    data["annotations"][0]["keypoints"] = values[:30].tolist()
    (tmp_path / "keypoints.json").write_text(json.dumps(data))
    with pytest.raises(
        InputError,
        match=r"field 'annotations\[0\].keypoints'\): 10 keypoints per person; known "
        r"layouts: body_25 \(25\)",
    ):
        read_imported(tmp_path, "s", "q")
    with pytest.raises(InputError, match="no pose-associated/, pose/, keypoints/ folder"):
        read_imported(tmp_path / "empty", "s", "q")


@pytest.mark.parametrize("rotation", [0, 90, 180, 270])
def test_imported_points_turn_upright_with_the_frame(rotation):
    from capture4d.views.frames import ViewMeta, upright, upright_intrinsics, upright_points

    meta = ViewMeta(np.eye(3), 64, 36, 30.0, rotation)
    image = np.zeros((36, 64), np.uint8)
    image[5, 40] = 255
    _, w, h = upright_intrinsics(meta, 1.0)
    turned = upright(image, rotation, (w, h))
    row, col = np.unravel_index(np.argmax(turned), turned.shape)
    np.testing.assert_allclose(upright_points(np.array([40.0, 5.0]), meta, 1.0), [col, row])


@pytest.fixture(scope="module")
def rendered_performer():
    """The demo performer (its look, the demo room) standing, seen from the front and from behind."""
    from scipy.spatial.transform import Rotation

    from capture4d.body.lbs import BodyModel
    from capture4d.body.model_file import STANDIN, load_body_model
    from capture4d.body.skeleton import JOINT_INDEX, canonical_to_world
    from capture4d.body.standin import build_standin
    from capture4d.demo.look import Look
    from capture4d.demo.render import Renderer
    from capture4d.demo.room import build_room

    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    standin = build_standin()
    look = Look(
        standin["v_template"], standin["weights"], standin["f"], standin["v_template"][standin["coco_face_vertices"]]
    )
    pose = torch.zeros(1, 23, 3, dtype=torch.float64)
    for side, sign in (("left", -1), ("right", 1)):  # arms down from the rest pose's T
        pose[0, JOINT_INDEX[f"{side}_shoulder"] - 1, 2] = sign * 1.2
    orient = torch.as_tensor(Rotation.from_matrix(canonical_to_world(0.0)).as_rotvec())[None]  # facing +x
    with torch.no_grad():
        out = model(orient, pose, torch.zeros(10, dtype=torch.float64), torch.tensor([[3.0, 2.5, 0.0]]).double())
    lift = np.array([0.0, 0.0, -out["vertices"][0, :, 2].min().item()])  # soles on the floor
    vertices = out["vertices"][0].numpy() + lift
    keypoints = model.keypoints(out["vertices"], out["joints"])[0].numpy() + lift
    K = np.array([[460.0, 0, 179.5], [0, 460.0, 319.5], [0, 0, 1]])
    renderer = Renderer(build_room(0))
    views = {}
    for name, side in (("front", 1.0), ("back", -1.0)):
        c2w = look_at(np.array([3.0 + side * 2.5, 2.5, 1.4]), np.array([3.0, 2.5, 0.85]))
        views[name] = (renderer.render(K, c2w, 360, 640, body=(vertices, model.data.faces, look)), K, c2w)
    return keypoints, views


@pytest.mark.parametrize("side", ["front", "back"])
def test_blazepose_finds_the_demo_performer_left_and_right_kept(rendered_performer, side):
    from capture4d.human.evaluate import detector_errors

    truth, views = rendered_performer
    frame, K, c2w = views[side]
    detected, _, masks = detect([frame.rgb], video=False)
    pixels, _ = project(truth, K, c2w)
    errors = detector_errors(detected, pixels[None], np.ones((1, len(truth)), bool))
    flipped = detector_errors(detected[:, list(KEYPOINT_FLIP)], pixels[None], np.ones((1, len(truth)), bool))
    assert errors["detection_rate"] == 1.0
    assert errors["median_px"] < 6.0 and flipped["median_px"] > 4 * errors["median_px"], (errors, flipped)
    overlap = (masks[0] & frame.person).sum() / (masks[0] | frame.person).sum()
    assert overlap > 0.8  # BlazePose's person mask (registration keeps features out of it) covers the body


def test_detector_errors_against_the_projected_truth():
    from capture4d.human.evaluate import detector_errors, project_truth

    K = np.array([[500.0, 0, 100], [0, 500.0, 100], [0, 0, 1]])
    c2w = np.stack([look_at(np.array([0.0, -3.0, 1.0 + 0.01 * f]), np.array([0.0, 0.0, 1.0])) for f in range(6)])
    truth = np.random.default_rng(0).uniform(-0.3, 0.3, (3, len(KEYPOINTS), 3)) + [0, 0, 1.0]
    # Recorded frames 1..5 of a performance that starts at frame 2: frame 1 sees its first pose,
    # frame 5 (past its end) its last.
    frame_ids = np.arange(1, 6)
    pixels, inside = project_truth(truth, c2w, K, (200, 200), frame_ids, start=2)
    np.testing.assert_allclose(pixels[0], project(truth[0], K, c2w[1])[0])
    np.testing.assert_allclose(pixels[4], project(truth[2], K, c2w[5])[0])
    detected = np.concatenate([pixels, np.ones(pixels.shape[:2] + (1,))], -1)
    detected[:, :5, 0] += 4.0  # the face 4 px off, the rest exact
    detected[1] = 0.0  # nobody found in one frame
    detected[2, 17:, 2] = 0.0  # no feet in another
    inside[3] = False  # the person out of view: not counted against the detection rate
    errors = detector_errors(detected, pixels, inside)
    assert errors["frames"] == 5 and errors["frames_in_view"] == 4 and errors["detection_rate"] == 0.75
    assert errors["groups"]["face"] == {"median_px": 4.0, "p90_px": 4.0}
    assert errors["groups"]["legs"]["median_px"] == 0.0 and errors["median_px"] == 0.0
    assert errors["keypoints_found"] == pytest.approx((3 * 23 - 6) / (4 * 23))
