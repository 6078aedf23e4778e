"""Rule scene_colmap: the scan's sparse model (pycolmap), its database and figures."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.scene.stages.scene_colmap import scene_colmap
from capture4d.settings import SceneColmap

o = snakemake.output
run_stage(
    snakemake.log[0],
    lambda: scene_colmap(
        snakemake.input.frames,
        (o.model, o.database, o.stats),
        settings(SceneColmap),
        snakemake.threads,
        scene=snakemake.wildcards.scene,
    ),
)
