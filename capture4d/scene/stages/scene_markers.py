"""Rule scene_markers: ArUco contact markers detected in the scan's images and triangulated at its
poses."""

from __future__ import annotations

import logging
from pathlib import Path

from ...io import read_image, read_json
from ...settings import SceneMarkers
from ...sheet import write_markers
from .. import markers
from ..frames import scan_from_json

log = logging.getLogger("capture4d")


MARKER_FIGURES = ("views", "residual_px", "residual_m", "side_m")  # markers.tsv's columns beyond the position


def scene_markers(frames: str | Path, out: str | Path, s: SceneMarkers, scene: str) -> None:
    """The ArUco markers found in the scan's images (``frames``: frames.json), triangulated at the
    scan's poses and written to ``out`` (markers.tsv, with each marker's views and residuals)."""
    scan = scan_from_json(read_json(frames))
    views = [(f.K, f.c2w, markers.detect(read_image(scan.root / f.image, scene))) for f in scan.frames]
    found = markers.triangulate_markers(views, s.min_views, s.max_error_px)
    rows = [
        {
            "scene": scene,
            "id": m["id"],
            "x": m["position"][0],
            "y": m["position"][1],
            "z": m["position"][2],
            "views": len(m["images"]),
            **{k: m[k] for k in MARKER_FIGURES[1:]},
        }
        for m in found
    ]
    seen = sorted({i for _, _, d in views for i in d})
    log.info(
        "scene %s: markers detected in the images %s; triangulated %s",
        scene,
        seen,
        [{k: row[k] for k in ("id", "x", "y", "z", *MARKER_FIGURES)} for row in rows],
    )
    write_markers(out, rows, extra_columns=MARKER_FIGURES)
