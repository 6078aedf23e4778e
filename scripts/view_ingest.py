"""Rule view_ingest: a SpectacularAI recording as the view's canonical intrinsics, trajectory and video."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
import os
from pathlib import Path

from capture4d.io import atomic_path, write_json
from capture4d.logs import run_stage
from capture4d.views.spectacular import ingest


def link(target: Path, path: Path) -> None:
    """A relative symbolic link at ``path`` to ``target``, put in place atomically."""
    with atomic_path(path) as tmp:
        tmp.unlink()
        tmp.symlink_to(os.path.relpath(target.resolve(), path.parent.resolve()))


def main():
    w = snakemake.wildcards
    result = ingest(Path(snakemake.input.log).parent, w.scene, w.sequence, snakemake.params.min_tracked_ratio)
    report = result["report"]
    log = logging.getLogger("capture4d")
    log.info(
        "%s/%s %s: %s tracked %d of %d frames in %.1f s; status %s; rotate_upright_cw %d",
        w.scene,
        w.sequence,
        w.view,
        report["sdk"],
        report["tracked"],
        report["frames"],
        report["vio_seconds"],
        report["status"],
        report["rotate_upright_cw"],
    )
    if report["video_frames"] > report["frames"]:
        log.warning(
            "%s/%s %s: the video has %d frames, data.jsonl %d frame lines; the last frames have no timestamp",
            w.scene,
            w.sequence,
            w.view,
            report["video_frames"],
            report["frames"],
        )
    if report["gaps"]:
        log.warning("%s/%s %s: frames without tracking (first, last): %s", w.scene, w.sequence, w.view, report["gaps"])
    # The video keeps its own container; FFmpeg (OpenCV's reader included) reads it from its content.
    link(result["video"], Path(snakemake.output.video))
    write_json(snakemake.output.intrinsics, result["intrinsics"])
    write_json(snakemake.output.trajectory, result["trajectory"])
    write_json(snakemake.output.report, report)


run_stage(snakemake.log[0], main)
