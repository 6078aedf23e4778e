"""Generate the whole demo capture: scene scans, two-phone sequences, sheets, ground truth.

Inputs go under ``data_root`` in the canonical layout (DESIGN §4); the ground truth
goes under ``truth_root``, apart from the inputs, and no pipeline stage reads it
except the evaluation rules.
"""

from __future__ import annotations

import json
import logging
import shutil
from pathlib import Path

import numpy as np
import open3d as o3d
import torch
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from ..body.lbs import BodyModel
from ..body.model_file import STANDIN, load_body_model
from ..body.skeleton import JOINT_INDEX, canonical_to_world
from ..body.soles import contact_point
from ..body.standin import build_standin
from ..io import atomic_path, write_json, write_npz
from ..settings import DemoCapture
from ..sheet import write_markers
from .look import Look
from .motion import VARIANTS, demo_plan, solve_motion
from .names import numbered
from .render import Renderer, RenderPool
from .room import build_room
from .scan import write_scan
from .sequence import camera_paths, plan_views, write_view

log = logging.getLogger("capture4d")
SKILL_OF_PHASE = {"walk": "follow", "sit": "sit", "climb": "climb"}
# The laser dot's mean place on the floor, from the first marker (where the performer waits):
# beside the performer's feet, where its wander can take it behind a leg in v1's view.
CUE_FROM_MARKER = np.array([0.19, 0.35, 0.001])
CUE_TREMOR_M = (0.004, 0.04)  # the hand's tremor (frame to frame) and slow wander, standard deviations


FPS = 30.0  # the phones' frame rate


def sole_forward(model: BodyModel, betas: torch.Tensor) -> float:
    """How far ahead of the ankles the feet's contact point lies, standing in the zero pose."""
    facing_x = torch.as_tensor(Rotation.from_matrix(canonical_to_world(0.0)).as_rotvec())[None]
    with torch.no_grad():
        out = model(facing_x, torch.zeros(1, 23, 3, dtype=betas.dtype), betas, torch.zeros(1, 3, dtype=betas.dtype))
    centre = contact_point(model.feet(out["vertices"]).numpy())[0]
    ankles = out["joints"][0, [JOINT_INDEX["left_ankle"], JOINT_INDEX["right_ankle"]]].numpy().mean(0)
    return float(centre[0] - ankles[0])


def demo_motion(model: BodyModel, betas: torch.Tensor, room, fps: float, variant: int = 0):
    """The demo's plan (``motion.VARIANTS``) and its motion (IK) for the body of shape ``betas``."""
    rest = model.rest_joints(betas).numpy()
    shaped = (model.v_template + torch.einsum("vck,k->vc", model.shapedirs, betas)).numpy()
    plan = demo_plan(room, rest[7, 1] - shaped[:, 1].min(), sole_forward(model, betas), variant)
    return plan, solve_motion(plan, rest, fps)


def laser_dot(centre: np.ndarray, frames: int, fps: float, rng: np.random.Generator) -> np.ndarray:
    """The dot of a hand-held laser pointer on the floor, per frame before the sync instant:
    slow wander of a few centimetres plus a millimetre tremor."""
    wander = gaussian_filter1d(rng.normal(0, 1, (frames, 2)), 0.3 * fps, axis=0)
    tremor = gaussian_filter1d(rng.normal(0, 1, (frames, 2)), 1.0, axis=0)
    path = CUE_TREMOR_M[1] * wander / wander.std(0) + CUE_TREMOR_M[0] * tremor / tremor.std(0)
    return centre + np.concatenate([path, np.zeros((frames, 1))], 1)


def generate(data_root: str | Path, truth_root: str | Path, settings: DemoCapture, workers: int = 1) -> tuple:
    """Every scene and sequence of ``names.demo_rows``, each frame rendered by ``workers`` processes side by
    side, and their ground truth; the sheet's rows and a summary per sequence."""
    data_root, truth_root = Path(data_root), Path(truth_root)
    rows, summary = [], {}
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    for i in range(settings.scenes):
        scene = numbered(settings.scene, i)
        # The first scene and its first sequence draw from the seed's own stream (the
        # one-sequence demo's); every other one from a stream of its own.
        rng = np.random.default_rng(settings.seed if i == 0 else (settings.seed, i))
        room = build_room(settings.seed + i, variant=i)
        log.info("demo capture: room %s built: %d textured objects", scene, len(room.objects))
        scene_dir = data_root / scene / "scene"
        sequences = [numbered(settings.sequence, j) for j in range(settings.sequences)]
        for folder in (scene_dir, *(data_root / scene / name for name in sequences)):
            shutil.rmtree(folder, ignore_errors=True)  # the demo owns them: no frame of an earlier run stays
        with RenderPool(Renderer(room), workers) as renderer:
            scan_poses = write_scan(room, renderer, scene_dir, settings.scan_frames, rng)
            write_scene_truth(room, truth_root / scene, scene, scan_poses)
            for j, sequence in enumerate(sequences):
                seq_rng = rng if j == 0 else np.random.default_rng((settings.seed, i, j))
                row, summary[f"{scene}/{sequence}"] = write_sequence(
                    room,
                    renderer,
                    model,
                    data_root / scene / sequence,
                    truth_root / scene / sequence,
                    settings,
                    seq_rng,
                    variant=i + j,
                )
                rows.append({"scene": scene, "sequence": sequence, **row})
    return rows, summary


def write_scene_truth(room, truth_scene: Path, scene: str, scan_poses: np.ndarray) -> None:
    """The room's true surface, markers and layout, apart from the inputs."""
    room_v, room_f = room.mesh()
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(room_v), o3d.utility.Vector3iVector(room_f))
    with atomic_path(truth_scene / "scene_mesh.ply") as tmp:
        o3d.io.write_triangle_mesh(str(tmp), mesh)
    write_markers(
        truth_scene / "markers.tsv",
        [{"scene": scene, "id": i, "x": p[0], "y": p[1], "z": p[2]} for i, p in room.markers.items()],
    )
    write_json(
        truth_scene / "scene.json",
        {
            "size": room.size,
            "markers": {str(i): p for i, p in room.markers.items()},
            "objects": {obj.name: [[lo, hi] for lo, hi in obj.boxes] for obj in room.objects},
            "scan_c2w": scan_poses,
        },
    )


def write_sequence(
    room,
    renderer: RenderPool,
    model: BodyModel,
    seq_dir: Path,
    truth_seq: Path,
    settings: DemoCapture,
    rng: np.random.Generator,
    variant: int,
) -> tuple[dict, dict]:
    """One performance filmed by two phones: the recordings, their ground truth, the sheet's row."""
    # The performer: a plausible adult shape, the scripted motion solved by IK.
    betas = np.clip(rng.normal(0.0, 0.6, 10), -1.5, 1.5)
    plan, motion, body, whole = perform(model, betas, room, settings, variant)
    log.info("demo capture: %s: the performer's motion solved (%d frames)", seq_dir.name, len(motion["transl"]))
    n = len(motion["transl"])
    paths = camera_paths(body["joints"][:, 0], FPS, room.size, rng)
    views = plan_views(paths, rng, drift_seed=settings.seed + variant)
    first = plan.contact_markers[0]
    cue = laser_dot(room.markers[first] + CUE_FROM_MARKER, max(v.lead_in for v in views), FPS, rng)
    standin = build_standin()
    look = Look(
        standin["v_template"], standin["weights"], standin["f"], standin["v_template"][standin["coco_face_vertices"]]
    )
    view_truth = {}
    for view in views:
        view_truth[view.name] = write_view(
            view,
            renderer,
            body["vertices"],
            model.data.faces,
            look,
            cue,
            seq_dir / view.name,
            FPS,
            rng,
            clock_offset_s=rng.uniform(100, 1000),
            phone_format=settings.phone_format,
        )
    row = sheet_row(plan, view_truth, n, whole, FPS)
    write_sequence_truth(truth_seq, motion, betas, body, view_truth, FPS)
    return row, {
        "frames": n,
        "variant": variant % len(VARIANTS),
        "person_pixels_min": {k: int(v["person_pixels"][v["start"] :].min()) for k, v in view_truth.items()},
        "cue_hidden_frames": {k: int((v["cue_pixels"][: v["start"]] == 0).sum()) for k, v in view_truth.items()},
    }


def perform(model: BodyModel, betas: np.ndarray, room, settings: DemoCapture, variant: int):
    """The plan, the motion (cut to ``settings.duration_s``), the body it moves (vertices, joints,
    keypoints and feet per frame) and the whole script's length in frames."""
    betas_t = torch.as_tensor(betas)
    plan, motion = demo_motion(model, betas_t, room, FPS, variant)
    whole = len(motion["transl"])
    n = whole if settings.duration_s is None else min(int(round(settings.duration_s * FPS)), whole)
    motion = {key: value[:n] for key, value in motion.items()}
    with torch.no_grad():
        out = model(
            *(torch.as_tensor(motion[k]) for k in ("global_orient", "body_pose")),
            betas_t,
            torch.as_tensor(motion["transl"]),
        )
    body = {
        "vertices": out["vertices"].numpy(),
        "joints": out["joints"].numpy(),
        "keypoints": model.keypoints(out["vertices"], out["joints"]).numpy(),
        "feet": model.feet(out["vertices"]).numpy(),
    }
    return plan, motion, body, whole


def sheet_row(plan, view_truth: dict, n: int, whole: int, fps: float) -> dict:
    """The sheet's row: the annotation a person would make (a performance cut short, ``n`` of
    the script's ``whole`` frames, never reaches the last marker). The markers themselves are
    found in the scan."""
    first, last_marker = plan.contact_markers
    last = n - 1
    skills = [
        [int(round(a * fps)), min(int(round(b * fps)) - 1, last), SKILL_OF_PHASE[label]]
        for a, b, label in plan.phases
        if label in SKILL_OF_PHASE and a * fps < last
    ]
    return {
        "indoor": True,
        "v1_start": view_truth["v1"]["start"],
        "v2_start": view_truth["v2"]["start"],
        "failed": False,
        "skills": json.dumps(skills),
        "contacts": json.dumps([[0, first], [last, last_marker]] if n == whole else [[0, first]]),
    }


def write_sequence_truth(truth_seq: Path, motion: dict, betas: np.ndarray, body: dict, view_truth: dict, fps: float):
    """The performance's ground truth, apart from the inputs: the body, each phone's cameras, the sync."""
    n = len(motion["transl"])
    write_npz(
        truth_seq / "body.npz",
        global_orient=motion["global_orient"],
        body_pose=motion["body_pose"],
        betas=betas,
        transl=motion["transl"],
        joints=body["joints"],
        keypoints=body["keypoints"],
        feet=body["feet"],
        frame_ids=np.arange(n),
        fps=fps,
    )
    for name, truth in view_truth.items():
        write_npz(truth_seq / f"cameras_{name}.npz", **truth)
    write_json(
        truth_seq / "sync.json",
        {"v1_start": view_truth["v1"]["start"], "v2_start": view_truth["v2"]["start"], "frames": n},
    )
