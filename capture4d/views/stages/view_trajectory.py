"""Rule view_trajectory: The phone's own SLAM trajectory, one upright-camera pose per frame, gaps
filled and reported."""

from __future__ import annotations

import logging
from pathlib import Path

from ...io import (
    describe,
    read_json,
    write_json,
    write_npz,
)
from ...settings import ViewTrajectory
from ..frames import sensor_to_upright
from ..trajectory import check_coverage, fill, read_samples

log = logging.getLogger("capture4d")


def view_trajectory(
    view_file: str | Path,
    trajectory: str | Path,
    outputs: tuple[str | Path, str | Path],
    s: ViewTrajectory,
    where: tuple[str, str, str],
) -> None:
    """The phone's trajectory (``trajectory``) checked, filled to one pose
    per frame of the view (``view_file``: view.json) and turned to the upright camera; ``outputs``:
    the poses (trajectory.npz) and what was filled (trajectory.json); ``where``: (scene, sequence, view)."""
    scene, sequence, view_name = where
    view = read_json(view_file)
    frames, poses = read_samples(trajectory, scene, sequence)
    check_coverage(
        frames,
        view["frames"],
        s.min_trajectory_coverage,
        s.max_trajectory_gap_frames,
        describe(trajectory, scene, sequence),
    )
    filled, report = fill(frames, poses, view["frames"])
    filled = filled @ sensor_to_upright(view["rotate_upright_cw"])
    log.info("%s/%s %s trajectory: %s", scene, sequence, view_name, report)
    write_npz(
        outputs[0],
        frame_ids=range(view["frames"]),
        c2w=filled,
        sampled=[f in set(frames.tolist()) for f in range(view["frames"])],
    )
    write_json(outputs[1], report)
