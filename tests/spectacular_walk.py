"""A small generated capture for the SpectacularAI test and benchmark (bench/spectacular.py imports
it from here): one phone walked through the demo room, written as a SpectacularAI recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from capture4d.demo.render import Renderer
from capture4d.demo.room import build_room
from capture4d.demo.sequence import SENSOR_SIZE, UPRIGHT_TO_SENSOR, sensor_K
from capture4d.demo.spectacular import write_recording
from capture4d.geometry import look_at


def walking_phone(n: int, fps: float) -> np.ndarray:
    """Sensor camera-to-world of a phone held upright, carried 2.5 m along the demo room's south
    side (starting and stopping at rest) with a walker's bob and sway, aimed at the far wall."""
    t = np.arange(n) / fps
    s = 0.5 * (1 - np.cos(np.pi * t / t[-1]))
    eye = np.stack(
        [1.5 + 2.5 * s, 0.8 + 0.015 * np.sin(2 * np.pi * 0.9 * t), 1.45 + 0.02 * np.sin(2 * np.pi * 1.8 * t)], 1
    )
    aim = np.stack(
        [1.8 + 2.5 * s + 0.1 * np.sin(2 * np.pi * 0.4 * t), np.full(n, 4.5), 0.7 + 0.05 * np.sin(2 * np.pi * 0.7 * t)],
        1,
    )
    return np.array([look_at(e, a) @ UPRIGHT_TO_SENSOR for e, a in zip(eye, aim)])


def write_walk(out_dir: str | Path, n: int = 150, fps: float = 30.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A small generated capture for tests and benchmarks: the demo room filmed by
    :func:`walking_phone`, written as a recording; returns the frame times and true poses."""
    renderer = Renderer(build_room(seed))
    K, (w, h) = sensor_K(), SENSOR_SIZE
    truth = walking_phone(n, fps)
    rng = np.random.default_rng(seed)
    frames = (
        np.clip(renderer.render(K, c2w, w, h).rgb + rng.normal(0, 2.0, (h, w, 3)), 0, 255).astype(np.uint8)
        for c2w in truth
    )
    times = 50.0 + np.arange(n) / fps
    write_recording(out_dir, frames, times, truth, K, w, h, rng)
    return times, truth
