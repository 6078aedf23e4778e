"""A phone's own SLAM trajectory, one pose per frame, with gaps filled.

Missing samples are interpolated (slerp for rotation, linear for position) between the
nearest samples on both sides; before the first or after the last sample the pose is
held. What was filled is reported, so a long gap is visible in the logs and QC.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..io import InputError, read_json


def read_samples(path, scene: str, sequence: str) -> tuple[np.ndarray, np.ndarray]:
    """Frame indices (N,) and camera-to-world poses (N, 4, 4) of the samples present."""
    data = read_json(path)
    frames, poses = [], []
    for i, sample in enumerate(data.get("frames", [])):
        where = f"{path} (scene {scene!r}, sequence {sequence!r}, field frames[{i}]"
        try:
            frame, pose = int(sample["frame"]), np.asarray(sample["c2w"], float)
        except (KeyError, TypeError, ValueError) as err:
            raise InputError(f"{where}): needs 'frame' and a 4x4 'c2w' ({err})") from None
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise InputError(f"{where}.c2w): expected a finite 4x4 matrix")
        frames.append(frame)
        poses.append(pose)
    if len(frames) < 2:
        raise InputError(f"{path} (scene {scene!r}, sequence {sequence!r}): fewer than two trajectory samples")
    frames = np.array(frames)
    order = np.argsort(frames)
    if np.any(np.diff(frames[order]) == 0):
        raise InputError(f"{path} (scene {scene!r}, sequence {sequence!r}): a frame has two trajectory samples")
    return frames[order], np.array(poses)[order]


def fill(frames: np.ndarray, poses: np.ndarray, n_frames: int) -> tuple[np.ndarray, dict]:
    """Poses for frames 0..n_frames-1 and a report of what was interpolated or held."""
    out = np.tile(np.eye(4), (n_frames, 1, 1))
    targets = np.arange(n_frames)
    inside = (targets >= frames[0]) & (targets <= frames[-1])
    slerp = Slerp(frames, Rotation.from_matrix(poses[:, :3, :3]))
    out[inside, :3, :3] = slerp(targets[inside]).as_matrix()
    for k in range(3):
        out[:, k, 3] = np.interp(targets, frames, poses[:, k, 3])  # np.interp holds the ends
    out[targets < frames[0], :3, :3] = poses[0, :3, :3]
    out[targets > frames[-1], :3, :3] = poses[-1, :3, :3]
    present = np.isin(targets, frames)
    gaps = np.diff(np.concatenate([[False], ~present, [False]]).astype(int))
    starts, ends = np.where(gaps == 1)[0], np.where(gaps == -1)[0]
    report = {"frames": n_frames, "samples": int(present.sum()), "filled": int((~present).sum()),
              "held_at_ends": int((~inside).sum()), "longest_gap": int((ends - starts).max()) if len(starts) else 0}
    return out, report
