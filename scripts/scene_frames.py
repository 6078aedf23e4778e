"""Rule scene_frames: read the scan folder into the canonical frame index."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.scene.frames import index_scan

# params.folder: the scan folder (its manifest is the rule's input when there is one).
run_stage(
    snakemake.log[0], lambda: index_scan(snakemake.params.folder, snakemake.output[0], scene=snakemake.wildcards.scene)
)
