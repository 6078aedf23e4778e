"""Rule export_scene: the scene mesh for simulators — OBJ + URDF, MuJoCo colliders, height map."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.logs import run_stage
from capture4d.sim.export_scene import ColliderSettings, SceneExports, export_scene

i, o = snakemake.input, snakemake.output
run_stage(
    snakemake.log[0],
    lambda: export_scene(
        i.mesh,
        i.heightmap,
        SceneExports(o.obj, o.urdf, o.mjcf, o.heightmap, o.report),
        settings(ColliderSettings),
        scene=snakemake.wildcards.scene,
    ),
)
