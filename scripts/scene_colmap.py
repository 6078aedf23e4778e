"""Rule scene_colmap: the sparse model in the scan's world, in COLMAP's binary format."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.logs import run_stage
from capture4d.scene.sparse_model import ColmapSettings, build_sparse_model

o = snakemake.output
run_stage(
    snakemake.log[0],
    lambda: build_sparse_model(
        snakemake.input.frames,
        (o.model, o.database, o.stats),
        settings(ColmapSettings),
        snakemake.threads,
        scene=snakemake.wildcards.scene,
    ),
)
