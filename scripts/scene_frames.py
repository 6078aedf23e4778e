"""Rule scene_frames: read the scan folder into the canonical frame index."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

from capture4d.io import write_json
from capture4d.logs import run_stage
from capture4d.scene.frames import read_scan


def main():
    scene = snakemake.wildcards.scene
    scan = read_scan(snakemake.params.folder, scene)  # the manifest is an input when there is one
    logging.getLogger("capture4d").info(
        "scene %s: %d scan frames, %d with depth",
        scene,
        len(scan.frames),
        sum(f.depth is not None for f in scan.frames),
    )
    write_json(snakemake.output[0], scan.to_json())


run_stage(snakemake.log[0], main)
