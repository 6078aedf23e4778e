"""Rule scene_tsdf: TSDF fusion of the scan's depth into mesh_raw.ply."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.logs import run_stage
from capture4d.scene.tsdf import TsdfSettings, fuse_scan

run_stage(
    snakemake.log[0],
    lambda: fuse_scan(
        snakemake.input.frames, snakemake.output[0], settings(TsdfSettings), scene=snakemake.wildcards.scene
    ),
)
