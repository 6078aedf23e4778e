"""Rule scene_frames: the scan read and checked into its canonical frame index."""

import _checkout  # noqa: F401  (first: puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.scene.stages.scene_frames import scene_frames

run_stage(
    snakemake.log[0], lambda: scene_frames(snakemake.params.folder, snakemake.output[0], snakemake.wildcards.scene)
)
