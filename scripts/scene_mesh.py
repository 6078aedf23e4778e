"""Rule scene_mesh: cleaned, simplified mesh.ply and the height map."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.logs import run_stage
from capture4d.scene.mesh import MeshSettings, mesh_and_height_map

o = snakemake.output
run_stage(
    snakemake.log[0],
    lambda: mesh_and_height_map(
        snakemake.input[0], (o.mesh, o.heightmap, o.stats), settings(MeshSettings), scene=snakemake.wildcards.scene
    ),
)
