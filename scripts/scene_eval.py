"""Rule scene_eval: the scene mesh against the ground truth, the sparse model's figures, the markers."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.scene.stages.scene_eval import scene_eval
from capture4d.settings import SceneEval

i = snakemake.input
run_stage(
    snakemake.log[0],
    lambda: scene_eval(
        (i.mesh, i.mesh_raw),
        (i.frames, i.colmap),
        i.truth,
        (i.markers, i.truth_markers) if i.get("truth_markers") else None,
        snakemake.output[0],
        settings(SceneEval),
        snakemake.params.indoor,
        scene=snakemake.wildcards.scene,
    ),
)
