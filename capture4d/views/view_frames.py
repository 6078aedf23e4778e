"""The view_frames stage: a phone's recorded frames upright and scaled, one JPEG per raw frame (a
missing frame filled with its nearest recorded neighbour), and view.json with the stored image's
intrinsics."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..io import InputError, atomic_dir, describe, write_image, write_json
from .frames import ViewMeta, describe_gaps, fill_source, gaps, iter_frames, read_meta, upright, upright_intrinsics


def _write_frames(
    staging: Path, view_dir: Path, meta: ViewMeta, size: tuple[int, int], jpeg_quality: int, where: tuple[str, str]
) -> tuple[list[int], dict[int, int]]:
    """Write every raw frame into ``staging``; (the recorded frame numbers, {filled frame: its source})."""
    recorded: list[int] = []
    filled: dict[int, int] = {}

    def write(frame: int, image: np.ndarray) -> None:
        write_image(staging / f"{frame:06d}.jpg", image, jpeg_quality)

    previous: tuple[int, np.ndarray] | None = None  # (frame number, upright image) of the last recorded frame
    for number, frame in iter_frames(view_dir, where[0], where[1], (meta.width, meta.height)):
        image = upright(frame, meta.rotation, size)
        for missing in range(previous[0] + 1 if previous else 0, number):
            if previous is not None and fill_source(missing, previous[0], number) == previous[0]:
                write(missing, previous[1])
                filled[missing] = previous[0]
            else:
                write(missing, image)
                filled[missing] = number
        write(number, image)
        recorded.append(number)
        previous = (number, image)
    return recorded, filled


def _check_gaps(recorded: list[int], filled: dict, max_gap_frames: int, view_dir: Path, where: tuple) -> None:
    if not recorded:
        raise InputError(f"{describe(view_dir, *where)}: the view has no frames")
    holes = gaps(recorded, recorded[-1] + 1)
    longest = max((b - a + 1 for a, b in holes), default=0)
    if longest > max_gap_frames:
        raise InputError(
            f"{describe(view_dir, *where)}: frames {describe_gaps(holes)} are missing "
            f"({len(filled)} of {recorded[-1] + 1}; the longest gap is {longest} frames, "
            f"views.max_gap_frames allows {max_gap_frames})"
        )


def view_frames(
    view_dir: str | Path,
    frames_out: str | Path,
    view_out: str | Path,
    scale: float,
    jpeg_quality: int,
    max_gap_frames: int,
    where: tuple[str, str, str],
) -> None:
    """Write the phone folder ``view_dir``'s frames (``frames_out``) and view.json (``view_out``);
    ``where``: (scene, sequence, view), named in messages."""
    log = logging.getLogger("capture4d")
    view_dir = Path(view_dir)
    scene_sequence = where[:2]
    meta = read_meta(view_dir, *scene_sequence)
    K, width, height = upright_intrinsics(meta, scale)
    with atomic_dir(frames_out) as staging:
        recorded, filled = _write_frames(staging, view_dir, meta, (width, height), jpeg_quality, scene_sequence)
        _check_gaps(recorded, filled, max_gap_frames, view_dir, scene_sequence)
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
            "scale": scale,
            "filled": {str(f): s for f, s in filled.items()},
        },
    )
