"""The demo sequence: two hand-held phones filming the performer, as their apps record it.

Each phone films upright (portrait) with a landscape sensor, so frames are stored
sideways with ``rotate_upright_cw: 90``, as phone recorders write them. Each phone's
trajectory is given in its own SLAM world: a random yaw and offset from the scene
world plus a drift of about 1% of the distance travelled, with a few samples missing.
The views start at different frames; a small bright spot is visible in both until
the sync instant, when it vanishes.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..geometry import invert, look_at, rigid, rot_z
from ..io import write_image, write_json
from .render import Renderer
from .spectacular import write_recording

SENSOR_SIZE = (640, 360)  # landscape sensor; upright frames are 360 x 640
FOCAL_PX = 460.0
CUE_RADIUS_PX = 3
# Upright camera axes -> sensor axes: sensor x is upright y, sensor y is upright -x.
UPRIGHT_TO_SENSOR = rigid(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), np.zeros(3))


def sensor_K() -> np.ndarray:
    w, h = SENSOR_SIZE
    return np.array([[FOCAL_PX, 0.0, (w - 1) / 2], [0.0, FOCAL_PX, (h - 1) / 2], [0.0, 0.0, 1.0]])


@dataclass
class ViewPlan:
    name: str
    lead_in: int  # frames recorded before the sync instant (the true v*_start)
    tail: int  # frames recorded after the performance ends
    c2w: np.ndarray  # (N, 4, 4) sensor camera-to-world in the scene world, per raw frame
    phone_from_scene: np.ndarray  # (4, 4)
    drift: np.ndarray  # (N, 3) translation drift in the phone world


def _track(performer_xy: np.ndarray, fps: float) -> np.ndarray:
    return gaussian_filter1d(performer_xy, 0.8 * fps, axis=0, mode="nearest")


def camera_paths(pelvis: np.ndarray, fps: float, room_size, rng: np.random.Generator) -> list[np.ndarray]:
    """Upright camera-to-world per synced frame for the two operators.

    Operator 1 walks along the south wall keeping level with the performer; operator 2
    along the east wall. Both aim at the performer, with hand-held jitter.
    """
    sx, sy, _ = room_size
    track = _track(pelvis[:, :2], fps)
    aim = gaussian_filter1d(pelvis, 0.3 * fps, axis=0, mode="nearest") + np.array([0.0, 0.0, 0.05])
    n = len(pelvis)
    eyes = [
        np.stack([np.clip(track[:, 0] - 0.6, 0.8, sx - 1.6), np.full(n, 0.55), np.full(n, 1.45)], 1),
        np.stack([np.full(n, sx - 0.65), np.clip(track[:, 1] - 0.9, 0.6, 2.7), np.full(n, 1.40)], 1),
    ]
    paths = []
    for eye in eyes:
        jitter = gaussian_filter1d(rng.normal(0, 1, (n, 4)), 0.25 * fps, axis=0) * 4.0
        eye = eye + np.concatenate([0.01 * jitter[:, :2], 0.01 * jitter[:, 2:3]], 1)
        paths.append(np.array([look_at(e, a + 0.03 * np.array([*j[:2], 0.0]), roll=0.01 * j[3])
                               for e, a, j in zip(eye, aim, jitter)]))
    return paths


def plan_views(paths: list[np.ndarray], rng: np.random.Generator, lead_ins=(37, 22), tails=(12, 19)) -> list[ViewPlan]:
    views = []
    for k, upright in enumerate(paths):
        lead_in, tail = lead_ins[k], tails[k]
        # Before the sync instant and after the end the operator holds the first/last pose.
        raw = np.concatenate([np.repeat(upright[:1], lead_in, 0), upright, np.repeat(upright[-1:], tail, 0)])
        c2w = raw @ UPRIGHT_TO_SENSOR
        yaw = rng.uniform(-np.pi, np.pi)
        offset = np.array([*rng.uniform(-5, 5, 2), rng.uniform(-0.5, 0.5)])
        travelled = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c2w[:, :3, 3], axis=0), axis=1))])
        heading = rng.uniform(-np.pi, np.pi) + np.linspace(0, 1.0, len(c2w))
        direction = np.stack([np.cos(heading), np.sin(heading), np.full(len(c2w), 0.2)], 1)
        drift = 0.01 * travelled[:, None] * direction / np.linalg.norm(direction, axis=1, keepdims=True)
        views.append(ViewPlan(f"v{k + 1}", lead_in, tail, c2w, rigid(rot_z(yaw), offset), drift))
    return views


def phone_trajectory(view: ViewPlan) -> np.ndarray:
    """The phone's own SLAM trajectory: the scene pose seen in its world, drifting."""
    poses = view.phone_from_scene @ view.c2w
    poses[:, :3, 3] += view.drift
    return poses


def _draw_cue(rgb: np.ndarray, depth: np.ndarray, cue: np.ndarray, K: np.ndarray, c2w: np.ndarray) -> None:
    w2c = invert(c2w)
    p = w2c[:3, :3] @ cue + w2c[:3, 3]
    if p[2] <= 0.1:
        return
    u, v = (K @ p)[:2] / p[2]
    h, w = depth.shape
    iu, iv = int(round(u)), int(round(v))
    if not (0 <= iu < w and 0 <= iv < h) or depth[iv, iu] < p[2] - 0.05:
        return  # out of view or hidden
    cv2.circle(rgb, (iu, iv), CUE_RADIUS_PX, (255, 235, 225), -1, lineType=cv2.LINE_AA)


def write_view(view: ViewPlan, renderer: Renderer, body_vertices: np.ndarray, faces: np.ndarray,
               colours: np.ndarray, cue: np.ndarray, out_dir: Path, fps: float, rng: np.random.Generator,
               clock_offset_s: float, phone_format: str = "canonical") -> dict:
    """Render and write one phone's recording; return its ground truth.

    ``phone_format`` canonical writes ``images/``, ``intrinsics.json`` and a drifting
    ``trajectory.json``; spectacular writes a SpectacularAI recording (video, IMU from the
    true trajectory, calibration), whose trajectory the SDK's VIO estimates.
    """
    K = sensor_K()
    w, h = SENSOR_SIZE
    n_raw = len(view.c2w)
    n_synced = len(body_vertices)
    person_px = np.zeros(n_raw, int)

    def frames():
        for f in range(n_raw):
            i = int(np.clip(f - view.lead_in, 0, n_synced - 1))
            frame = renderer.render(K, view.c2w[f], w, h, body=(body_vertices[i], faces, colours))
            rgb = frame.rgb.copy()
            if f < view.lead_in:
                _draw_cue(rgb, frame.depth, cue, K, view.c2w[f])
            person_px[f] = frame.person.sum()
            yield np.clip(rgb + rng.normal(0, 2.0, rgb.shape), 0, 255).astype(np.uint8)

    times = clock_offset_s + np.arange(n_raw) / fps
    if phone_format == "spectacular":
        write_recording(out_dir, frames(), times, view.c2w, K, w, h, rng)
    else:
        for f, rgb in enumerate(frames()):
            write_image(out_dir / "images" / f"{f:06d}.jpg", rgb, jpeg_quality=92)
        poses = phone_trajectory(view)
        keep = np.ones(n_raw, bool)
        keep[rng.choice(np.arange(1, n_raw - 1), size=max(n_raw // 50, 1), replace=False)] = False
        gap = rng.integers(n_raw // 3, 2 * n_raw // 3)
        keep[gap:gap + 5] = False
        samples = [{"frame": f, "timestamp": times[f], "c2w": poses[f]} for f in range(n_raw) if keep[f]]
        write_json(out_dir / "intrinsics.json", {"K": K, "width": w, "height": h, "fps": fps,
                                                 "rotate_upright_cw": 90})
        write_json(out_dir / "trajectory.json", {"world": "phone SLAM (metric, Z up, own origin and yaw)",
                                                 "frames": samples})
    return {"frame_ids": np.arange(n_raw), "c2w": view.c2w, "K": K, "start": view.lead_in,
            "phone_from_scene": view.phone_from_scene, "person_pixels": person_px}
