"""A phone's own SLAM trajectory, one pose per frame, with gaps filled.

Missing samples are interpolated (slerp for rotation, linear for position) between the
nearest samples on both sides; before the first or after the last sample the pose is
held. What was filled is reported, and :func:`check_coverage` refuses a trajectory whose
samples cover too few of the frames or leave too long a gap (ends included).
"""

from __future__ import annotations


import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..io import InputError, check_rigid, describe, read_json
from .frames import describe_gaps, gaps


def read_samples(path, scene: str, sequence: str) -> tuple[np.ndarray, np.ndarray]:
    """Frame numbers (N,) and camera-to-world poses (N, 4, 4) of the samples present, in frame order."""
    data = read_json(path)
    samples = data.get("frames") if isinstance(data, dict) else None
    if not isinstance(samples, list):
        raise InputError(f"{describe(path, scene, sequence, 'frames')}: expected a list of samples")
    frames, poses = [], []
    for i, sample in enumerate(samples):
        where = describe(path, scene, sequence, f"frames[{i}]")
        try:
            frame, pose = sample["frame"], np.asarray(sample["c2w"], float)
        except (KeyError, TypeError, ValueError) as err:
            raise InputError(f"{where}: needs 'frame' and a 4x4 'c2w' ({err})") from None
        if isinstance(frame, bool) or not isinstance(frame, (int, float)) or frame != int(frame) or frame < 0:
            raise InputError(
                f"{describe(path, scene, sequence, f'frames[{i}].frame')}: expected a frame "
                f"number (a whole number from 0), got {frame!r}"
            )
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise InputError(f"{describe(path, scene, sequence, f'frames[{i}].c2w')}: expected a finite 4x4 matrix")
        check_rigid(pose, f"{describe(path, scene, sequence, f'frames[{i}].c2w')} (frame {int(frame)})")
        frames.append(int(frame))
        poses.append(pose)
    if len(frames) < 2:
        raise InputError(f"{describe(path, scene, sequence)}: fewer than two trajectory samples")
    frames = np.array(frames)
    order = np.argsort(frames, kind="stable")
    repeated = frames[order][1:][np.diff(frames[order]) == 0]
    if len(repeated):
        raise InputError(f"{describe(path, scene, sequence)}: frame {repeated[0]} has two trajectory samples")
    return frames[order], np.array(poses)[order]


def check_coverage(frames: np.ndarray, n_frames: int, min_coverage: float, max_gap: int, where: str) -> None:
    """Refuse samples that cover less than ``min_coverage`` of frames 0..n_frames-1 or leave a gap of
    more than ``max_gap`` frames (before the first and after the last sample included)."""
    holes = gaps(frames, n_frames)
    longest = max((b - a + 1 for a, b in holes), default=0)
    missing = sum(b - a + 1 for a, b in holes)
    coverage = 1 - missing / n_frames
    if coverage < min_coverage or longest > max_gap:
        raise InputError(
            f"{where}: the trajectory covers {n_frames - missing} of {n_frames} frames "
            f"({100 * coverage:.1f} %; missing frames {describe_gaps(holes)}); "
            f"views.min_trajectory_coverage is {min_coverage}, views.max_trajectory_gap_frames "
            f"{max_gap}, the longest gap here {longest}"
        )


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
    holes = gaps(frames, n_frames)
    report = {
        "frames": n_frames,
        "samples": int(np.isin(frames, targets).sum()),
        "filled": sum(b - a + 1 for a, b in holes),
        "held_at_ends": int((~inside).sum()),
        "longest_gap": max((b - a + 1 for a, b in holes), default=0),
        "gaps": [list(h) for h in holes],
        "samples_after_last_frame": int((frames >= n_frames).sum()),
    }
    return out, report
