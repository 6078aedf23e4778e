"""Rule export_scene: the scene for simulators (OBJ, URDF, MJCF colliders, height map)."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.settings import ExportScene
from capture4d.sim.stages.export_scene import SceneExports, export_scene

i, o = snakemake.input, snakemake.output
run_stage(
    snakemake.log[0],
    lambda: export_scene(
        i.mesh,
        i.heightmap,
        SceneExports(o.obj, o.urdf, o.mjcf, o.heightmap, o.report),
        settings(ExportScene),
        scene=snakemake.wildcards.scene,
    ),
)
