"""Rule scene_mesh: the raw mesh cleaned and decimated (pymeshlab), and its height map."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.scene.stages.scene_mesh import scene_mesh
from capture4d.settings import SceneMesh

o = snakemake.output
run_stage(
    snakemake.log[0],
    lambda: scene_mesh(
        snakemake.input[0], (o.mesh, o.heightmap, o.stats), settings(SceneMesh), scene=snakemake.wildcards.scene
    ),
)
