"""Rule scene_markers: ArUco contact markers found in the scan's images and triangulated."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.scene.stages.scene_markers import scene_markers
from capture4d.settings import SceneMarkers

run_stage(
    snakemake.log[0],
    lambda: scene_markers(
        snakemake.input.frames, snakemake.output[0], settings(SceneMarkers), scene=snakemake.wildcards.scene
    ),
)
