"""Rule scene_markers: ArUco contact markers found in the scan's images, triangulated in the scene world."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.scene.find_markers import find_markers

p = snakemake.params
run_stage(
    snakemake.log[0],
    lambda: find_markers(
        snakemake.input.frames, snakemake.output[0], p.min_views, p.max_error_px, scene=snakemake.wildcards.scene
    ),
)
