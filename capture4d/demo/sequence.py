"""The demo sequence: two hand-held phones filming the performer, as their apps record it.

Each phone films upright (portrait) with a landscape sensor, so frames are stored
sideways with ``rotate_upright_cw: 90``, as phone recorders write them. Each phone's
trajectory is given in its own SLAM world: a random yaw and offset from the scene
world, and the drift of a phone's visual-inertial odometry (:func:`vio_drift`): heading
about 0.25 deg and tilt about 0.03 deg per metre walked, and about 1% of the distance in
translation, with a few samples missing. The drift changes only trajectory.json, never
the rendered frames.
The views start at different frames; a laser pointer's dot (a few pixels, white core,
red halo, wandering with the hand that holds it, hidden when something is in front of
it) is on the floor in view of both until the sync instant, when it vanishes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from ..geometry import look_at, rigid, rot_z, world_to_camera
from ..io import write_image, write_json
from ..logs import Progress
from .render import Renderer, RenderPool
from .spectacular import write_recording

SENSOR_SIZE = (640, 360)  # landscape sensor; upright frames are 360 x 640
FOCAL_PX = 460.0
CUE_RADIUS_PX = 2.0  # the laser dot's red halo (about 4 px across); its saturated core is under half that
CUE_HALO_RGB = np.array([235.0, 30.0, 25.0])  # laser light added to the surface's own colour, at the centre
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
    drift: np.ndarray  # (N, 4, 4) the odometry's error per raw frame: drifted pose = drift @ c2w


@dataclass(frozen=True)
class DriftModel:
    """How a phone's visual-inertial odometry drifts, per metre walked."""

    heading_deg_per_m: float = 0.25  # about the vertical: the gyro's unobservable axis
    tilt_deg_per_m: float = 0.03  # about each horizontal axis (gravity keeps it small)
    translation: float = 0.01  # position error per metre walked, besides the rotation's
    correlation_m: float = 2.0  # the drift rate wanders over this distance


def _wandering_rate(travelled: np.ndarray, correlation_m: float, rng: np.random.Generator) -> np.ndarray:
    """A smooth random rate of unit RMS along the path, at each ``travelled`` distance."""
    step = correlation_m / 20
    grid = np.arange(0.0, max(travelled[-1], 25 * correlation_m) + step, step)
    rate = gaussian_filter1d(rng.normal(0, 1, len(grid)), 10.0, mode="wrap")
    return np.interp(travelled, grid, rate / rate.std())


def vio_drift(c2w: np.ndarray, model: DriftModel, rng: np.random.Generator, heading0: float = 0.0) -> np.ndarray:
    """(N, 4, 4) odometry error along the camera path ``c2w``: ``drift @ c2w`` is what the phone records.

    The odometry integrates each step with its current rotation error, so the error is a
    rotation about the phone's current position, accumulated along the path: heading and
    tilt change at rates that wander (RMS as ``model`` says, per metre walked), and each
    step's length is off by ``model.translation`` in a slowly turning direction
    (``heading0`` is where it starts). Standing still adds no drift.
    """
    position = c2w[:, :3, 3]
    step = np.diff(position, axis=0)
    length = np.linalg.norm(step, axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(length)])
    middle = (travelled[1:] + travelled[:-1]) / 2
    rates = np.stack(
        [
            _wandering_rate(middle, model.correlation_m, rng) * np.radians(deg)
            for deg in (model.tilt_deg_per_m, model.tilt_deg_per_m, model.heading_deg_per_m)
        ],
        1,
    )
    heading = heading0 + np.linspace(0, 1.0, len(step))
    direction = np.stack([np.cos(heading), np.sin(heading), np.full(len(step), 0.2)], 1)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    error = np.eye(3)
    drifted = position[0].copy()
    drift = np.empty((len(c2w), 4, 4))
    drift[0] = np.eye(4)
    for i in range(len(step)):
        drifted = drifted + error @ step[i] + model.translation * length[i] * direction[i]
        error = Rotation.from_rotvec(rates[i] * length[i]).as_matrix() @ error
        drift[i + 1] = rigid(error, drifted - error @ position[i + 1])
    return drift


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
        paths.append(
            np.array(
                [look_at(e, a + 0.03 * np.array([*j[:2], 0.0]), roll=0.01 * j[3]) for e, a, j in zip(eye, aim, jitter)]
            )
        )
    return paths


def plan_views(
    paths: list[np.ndarray],
    rng: np.random.Generator,
    lead_ins=(37, 22),
    tails=(12, 19),
    drift: DriftModel = DriftModel(),
    drift_seed: int = 0,
) -> list[ViewPlan]:
    """The raw recordings' camera paths and phone worlds. The drift's own random numbers
    come from ``drift_seed``, so the model can change without changing ``rng``'s draws
    (and so the rendered frames)."""
    views = []
    for k, upright in enumerate(paths):
        lead_in, tail = lead_ins[k], tails[k]
        # Before the sync instant and after the end the operator holds the first/last pose.
        raw = np.concatenate([np.repeat(upright[:1], lead_in, 0), upright, np.repeat(upright[-1:], tail, 0)])
        c2w = raw @ UPRIGHT_TO_SENSOR
        yaw = rng.uniform(-np.pi, np.pi)
        offset = np.array([*rng.uniform(-5, 5, 2), rng.uniform(-0.5, 0.5)])
        heading0 = rng.uniform(-np.pi, np.pi)
        error = vio_drift(c2w, drift, np.random.default_rng([drift_seed, k]), heading0)
        views.append(ViewPlan(f"v{k + 1}", lead_in, tail, c2w, rigid(rot_z(yaw), offset), error))
    return views


def phone_trajectory(view: ViewPlan) -> np.ndarray:
    """The phone's own SLAM trajectory: the scene pose seen in its world, drifting."""
    return view.phone_from_scene @ view.drift @ view.c2w


def _draw_cue(rgb: np.ndarray, depth: np.ndarray, cue: np.ndarray, K: np.ndarray, c2w: np.ndarray) -> int:
    """Add a laser dot at its sub-pixel position: red light on the surface, a saturated
    white core; pixels where something is in front of the dot stay as they are.
    Returns how many of the dot's pixels were visible."""
    p = world_to_camera(cue[None], c2w)[0]
    if p[2] <= 0.1:
        return 0
    u, v = (K @ p)[:2] / p[2]
    h, w = depth.shape
    reach = int(np.ceil(3 * CUE_RADIUS_PX))
    rows = np.arange(max(int(v) - reach, 0), min(int(v) + reach + 2, h))
    cols = np.arange(max(int(u) - reach, 0), min(int(u) + reach + 2, w))
    if not len(rows) or not len(cols):
        return 0  # out of view
    d2 = (cols[None, :] - u) ** 2 + (rows[:, None] - v) ** 2
    visible = depth[np.ix_(rows, cols)] >= p[2] - 0.05
    halo = np.exp(-d2 / (2 * CUE_RADIUS_PX**2)) * visible
    core = np.exp(-d2 / (2 * (0.4 * CUE_RADIUS_PX) ** 2)) * visible
    patch = rgb[np.ix_(rows, cols)].astype(np.float64) + halo[..., None] * CUE_HALO_RGB
    patch += core[..., None] * (np.array([255.0, 250.0, 245.0]) - patch).clip(0)
    rgb[np.ix_(rows, cols)] = patch.clip(0, 255).astype(np.uint8)
    return int((visible & (d2 <= CUE_RADIUS_PX**2)).sum())


def write_view(
    view: ViewPlan,
    renderer: Renderer | RenderPool,
    body_vertices: np.ndarray,
    faces: np.ndarray,
    look,
    cue: np.ndarray,
    out_dir: Path,
    fps: float,
    rng: np.random.Generator,
    clock_offset_s: float,
    phone_format: str,
) -> dict:
    """Render and write one phone's recording; return its ground truth. ``cue`` is the laser
    dot's position per frame before the sync instant, its last row the last one before it vanishes.

    ``phone_format`` canonical writes ``images/``, ``intrinsics.json`` and a drifting
    ``trajectory.json``; spectacular writes a SpectacularAI recording (video, IMU from the
    true trajectory, calibration), whose trajectory the SDK's VIO estimates.
    """
    K = sensor_K()
    w, h = SENSOR_SIZE
    n_raw = len(view.c2w)
    truth = {
        "frame_ids": np.arange(n_raw),
        "c2w": view.c2w,
        "K": K,
        "start": view.lead_in,
        "phone_from_scene": view.phone_from_scene,
        "person_pixels": np.zeros(n_raw, int),
        "cue_pixels": np.zeros(n_raw, int),
    }
    frames = _filmed(view, renderer, (body_vertices, faces, look), cue, rng, truth, out_dir)
    times = clock_offset_s + np.arange(n_raw) / fps
    if phone_format == "spectacular":
        write_recording(out_dir, frames, times, view.c2w, K, w, h, rng)
    else:
        _write_canonical(out_dir, frames, phone_trajectory(view), times, fps, rng)
    return truth


def _filmed(view: ViewPlan, renderer, body, cue: np.ndarray, rng: np.random.Generator, truth: dict, out_dir: Path):
    """The phone's frames as it records them (the laser dot before the sync instant, sensor
    noise), lazily; each frame's person and cue pixels counted into ``truth``."""
    K, (w, h) = truth["K"], SENSOR_SIZE
    n_raw, n_synced = len(view.c2w), len(body[0])
    progress = Progress(f"demo capture: rendering {out_dir.parent.name} {view.name}", n_raw, unit="frames")
    synced = np.clip(np.arange(n_raw) - view.lead_in, 0, n_synced - 1)
    jobs = ((K, view.c2w[f], w, h, (body[0][synced[f]], body[1], body[2])) for f in range(n_raw))
    for f, frame in enumerate(renderer.frames(jobs)):
        progress(f + 1)
        rgb = frame.rgb.copy()
        if f < view.lead_in:
            truth["cue_pixels"][f] = _draw_cue(rgb, frame.depth, cue[len(cue) - view.lead_in + f], K, view.c2w[f])
        truth["person_pixels"][f] = frame.person.sum()
        yield np.clip(rgb + rng.normal(0, 2.0, rgb.shape), 0, 255).astype(np.uint8)


def _write_canonical(out_dir: Path, frames, poses: np.ndarray, times: np.ndarray, fps: float, rng) -> None:
    """``images/``, ``intrinsics.json`` and the phone's ``trajectory.json`` (``poses`` per frame), with
    a few samples missing as a phone's SLAM drops them."""
    for f, rgb in enumerate(frames):
        write_image(out_dir / "images" / f"{f:06d}.jpg", rgb, jpeg_quality=92)
    n_raw = len(poses)
    keep = np.ones(n_raw, bool)
    keep[rng.choice(np.arange(1, n_raw - 1), size=max(n_raw // 50, 1), replace=False)] = False
    gap = rng.integers(n_raw // 3, 2 * n_raw // 3)
    keep[gap : gap + 5] = False
    samples = [{"frame": f, "timestamp": times[f], "c2w": poses[f]} for f in range(n_raw) if keep[f]]
    w, h = SENSOR_SIZE
    write_json(
        out_dir / "intrinsics.json", {"K": sensor_K(), "width": w, "height": h, "fps": fps, "rotate_upright_cw": 90}
    )
    write_json(
        out_dir / "trajectory.json", {"world": "phone SLAM (metric, Z up, own origin and yaw)", "frames": samples}
    )
