"""Rule scene_markers: ArUco contact markers found in the scan's images, triangulated in the scene world."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

from capture4d.io import read_image, read_json
from capture4d.logs import run_stage
from capture4d.scene import markers
from capture4d.scene.frames import scan_from_json
from capture4d.sheet import write_markers

REPORTED = ("views", "residual_px", "residual_m", "side_m")


def main():
    p, scene = snakemake.params, snakemake.wildcards.scene
    scan = scan_from_json(read_json(snakemake.input.frames))
    views = [(f.K, f.c2w, markers.detect(read_image(scan.root / f.image, scene))) for f in scan.frames]
    found = markers.triangulate_markers(views, p.min_views, p.max_error_px)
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
    write_markers(snakemake.output[0], rows, extra_columns=REPORTED)


run_stage(snakemake.log[0], main)
