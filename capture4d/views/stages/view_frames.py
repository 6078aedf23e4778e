"""Rule view_frames: Frames from the phone's images/ or video by frame number, each decoded and
checked, turned upright and scaled, short gaps filled (listed in view.json); intrinsics of the
stored image."""

from __future__ import annotations

import logging
from pathlib import Path

from ...io import (
    atomic_dir,
    write_json,
)
from ...settings import ViewFrames
from ..frames import check_gaps, read_meta, upright_intrinsics, write_upright_frames

log = logging.getLogger("capture4d")


def view_frames(
    view_dir: str | Path,
    frames_out: str | Path,
    view_out: str | Path,
    s: ViewFrames,
    where: tuple[str, str, str],
) -> None:
    """The phone folder ``view_dir``'s frames upright and scaled, one JPEG per raw frame (a missing
    frame filled with its nearest recorded neighbour) in ``frames_out``, and view.json (``view_out``)
    with the stored image's intrinsics; ``where``: (scene, sequence, view), named in messages."""
    view_dir = Path(view_dir)
    scene_sequence = where[:2]
    meta = read_meta(view_dir, *scene_sequence)
    K, width, height = upright_intrinsics(meta, s.scale)
    with atomic_dir(frames_out) as staging:
        recorded, filled = write_upright_frames(
            staging, view_dir, meta, (width, height), s.jpeg_quality, scene_sequence
        )
        check_gaps(recorded, filled, s.max_gap_frames, view_dir, scene_sequence)
    count = recorded[-1] + 1
    name = f"{where[0]}/{where[1]} {where[2]}"
    if filled:
        log.warning(
            "%s: %d missing frames filled with their nearest recorded neighbour: %s",
            name,
            len(filled),
            ", ".join(f"{f}<-{s}" for f, s in filled.items()),
        )
    log.info(
        "%s: %d frames (%d recorded, %d filled), upright %dx%d", name, count, len(recorded), len(filled), width, height
    )
    write_json(
        view_out,
        {
            "K": K,
            "width": width,
            "height": height,
            "fps": meta.fps,
            "frames": count,
            "rotate_upright_cw": meta.rotation,
            "scale": s.scale,
            "filled": {str(f): s for f, s in filled.items()},
        },
    )
