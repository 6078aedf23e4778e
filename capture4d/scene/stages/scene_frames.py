"""Rule scene_frames: Read the scan (canonical or nerfstudio layout) into the canonical frame
index."""

from __future__ import annotations

import logging
from pathlib import Path

from ...io import write_json
from ..frames import read_scan

log = logging.getLogger("capture4d")


def scene_frames(scene_dir: str | Path, out: str | Path, scene: str) -> None:
    """The scan folder ``scene_dir`` (either layout) read and written as the canonical frame index
    ``out`` (frames.json)."""
    scan = read_scan(scene_dir, scene)
    log.info(
        "scene %s: %d scan frames, %d with depth",
        scene,
        len(scan.frames),
        sum(f.depth is not None for f in scan.frames),
    )
    write_json(out, scan.to_json())
