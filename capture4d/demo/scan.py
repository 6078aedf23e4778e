"""The scene scan of the demo room: RGB-D keyframes with poses, as a phone scan gives them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry import look_at
from ..io import write_image, write_json
from ..logs import Progress
from .render import Renderer, RenderPool
from .room import Room

SCAN_K = np.array([[520.0, 0.0, 319.5], [0.0, 520.0, 239.5], [0.0, 0.0, 1.0]])
SCAN_SIZE = (640, 480)
DEPTH_SCALE = 0.001  # uint16 millimetres
MAX_DEPTH_M = 5.0  # beyond this the phone's depth sensor reports nothing


def scan_poses(room: Room, n_frames: int, rng: np.random.Generator) -> np.ndarray:
    """Camera-to-world poses on two loops: facing the walls, then facing the room's middle."""
    sx, sy, _ = room.size
    centre = np.array([sx / 2, sy / 2])
    poses = []
    n_out = n_frames // 2
    for i in range(n_frames):
        outward = i < n_out
        k = i if outward else i - n_out
        count = n_out if outward else n_frames - n_out
        angle = 2 * np.pi * k / count + rng.uniform(-0.05, 0.05)
        radius = np.array([1.3, 1.0]) if outward else np.array([2.4, 1.9])
        xy = centre + radius * np.array([np.cos(angle), np.sin(angle)])
        eye = np.array([*xy, rng.uniform(1.3, 1.6)])
        if outward:
            pitch = -0.15 if k % 2 == 0 else -0.6
            look = np.array([np.cos(angle), np.sin(angle)])
            target = eye + np.array([*look, np.tan(pitch)])
        else:
            target = np.array([*(centre + rng.uniform(-0.6, 0.6, 2)), 0.2])
        poses.append(look_at(eye, target, roll=rng.uniform(-0.05, 0.05)))
    return np.array(poses)


def write_scan(
    room: Room, renderer: Renderer | RenderPool, scene_dir: Path, n_frames: int, rng: np.random.Generator
) -> np.ndarray:
    """Render and write ``images/``, ``depth/`` and ``cameras.json``; return the poses."""
    poses = scan_poses(room, n_frames, rng)
    width, height = SCAN_SIZE
    frames = []
    rendered = renderer.frames((SCAN_K, c2w, width, height, None) for c2w in poses)
    progress = Progress(f"demo capture: rendering the scan of {scene_dir.parent.name}", n_frames, unit="frames")
    for i, (c2w, frame) in enumerate(zip(poses, rendered)):
        progress(i + 1)
        rgb = np.clip(frame.rgb + rng.normal(0, 2.0, frame.rgb.shape), 0, 255).astype(np.uint8)
        depth = frame.depth + rng.normal(0, 1, frame.depth.shape) * (0.002 + 0.003 * frame.depth)
        depth[(frame.depth <= 0) | (frame.depth > MAX_DEPTH_M)] = 0
        name = f"{i:06d}"
        write_image(scene_dir / "images" / f"{name}.jpg", rgb)
        write_image(scene_dir / "depth" / f"{name}.png", np.round(depth / DEPTH_SCALE).astype(np.uint16))
        frames.append(
            {
                "image": f"images/{name}.jpg",
                "depth": f"depth/{name}.png",
                "K": SCAN_K,
                "width": width,
                "height": height,
                "c2w": c2w,
            }
        )
    write_json(scene_dir / "cameras.json", {"depth_scale": DEPTH_SCALE, "frames": frames})
    return poses
