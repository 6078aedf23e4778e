"""The scene_markers stage: ArUco contact markers found in the scan's images and triangulated in the
scene's world (``capture4d.scene.markers``), written as markers.tsv."""

from __future__ import annotations

import logging
from pathlib import Path

from ..io import read_image, read_json
from ..sheet import write_markers
from . import markers
from .frames import scan_from_json

REPORTED = ("views", "residual_px", "residual_m", "side_m")


def find_markers(frames: str | Path, out: str | Path, min_views: int, max_error_px: float, scene: str) -> None:
    """Find the markers in the scan's images (``frames``: frames.json) and write them to ``out``."""
    scan = scan_from_json(read_json(frames))
    views = [(f.K, f.c2w, markers.detect(read_image(scan.root / f.image, scene))) for f in scan.frames]
    found = markers.triangulate_markers(views, min_views, max_error_px)
    rows = [
        {
            "scene": scene,
            "id": m["id"],
            "x": m["position"][0],
            "y": m["position"][1],
            "z": m["position"][2],
            "views": len(m["images"]),
            **{k: m[k] for k in REPORTED[1:]},
        }
        for m in found
    ]
    seen = sorted({i for _, _, d in views for i in d})
    logging.getLogger("capture4d").info(
        "scene %s: markers detected in the images %s; triangulated %s",
        scene,
        seen,
        [{k: row[k] for k in ("id", "x", "y", "z", *REPORTED)} for row in rows],
    )
    write_markers(out, rows, extra_columns=REPORTED)
