"""Rule scene_tsdf: TSDF fusion of the scan's depth frames into the raw mesh."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.scene.stages.scene_tsdf import scene_tsdf
from capture4d.settings import SceneTsdf

p = snakemake.params
run_stage(
    snakemake.log[0],
    lambda: scene_tsdf(
        snakemake.input.frames, snakemake.output[0], settings(SceneTsdf), p.indoor, scene=snakemake.wildcards.scene
    ),
)
