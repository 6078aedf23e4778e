"""Rule view_ingest: A SpectacularAI recording through the SDK's VIO: the view's canonical
intrinsics, trajectory and video."""

from __future__ import annotations

import logging
from pathlib import Path

from ...io import (
    write_json,
    write_link,
)
from ...settings import ViewIngest
from ..spectacular import ingest

log = logging.getLogger("capture4d")


def _log_report(report: dict, name: str) -> None:
    """The VIO's figures, and warnings for frames without a timestamp or without tracking."""
    log.info(
        "%s: %s tracked %d of %d frames in %.1f s; status %s; rotate_upright_cw %d",
        name,
        report["sdk"],
        report["tracked"],
        report["frames"],
        report["vio_seconds"],
        report["status"],
        report["rotate_upright_cw"],
    )
    if report["video_frames"] > report["frames"]:
        log.warning(
            "%s: the video has %d frames, data.jsonl %d frame lines; the last frames have no timestamp",
            name,
            report["video_frames"],
            report["frames"],
        )
    if report["gaps"]:
        log.warning("%s: frames without tracking (first, last): %s", name, report["gaps"])


def view_ingest(
    log_file: str | Path,
    outputs: tuple[str | Path, str | Path, str | Path, str | Path],
    s: ViewIngest,
    where: tuple[str, str, str],
) -> None:
    """A SpectacularAI recording (its data.jsonl ``log_file``) through the SDK's VIO, as the view's
    canonical recording; ``outputs``: intrinsics.json, trajectory.json, the video's link and the
    report (ingest.json); ``where``: (scene, sequence, view)."""
    intrinsics, trajectory, video, report_out = outputs
    scene, sequence, view = where
    result = ingest(Path(log_file).parent, scene, sequence, s.min_tracked_ratio)
    _log_report(result["report"], f"{scene}/{sequence} {view}")
    # The video keeps its own container; FFmpeg (OpenCV's reader included) reads it from its content.
    write_link(result["video"], Path(video))
    write_json(intrinsics, result["intrinsics"])
    write_json(trajectory, result["trajectory"])
    write_json(report_out, result["report"])
