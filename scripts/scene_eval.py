"""Rule scene_eval: mesh accuracy against ground truth, and the sparse model's figures."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.scene.evaluate_scene import evaluate_scene

i, p = snakemake.input, snakemake.params
run_stage(
    snakemake.log[0],
    lambda: evaluate_scene(
        (i.mesh, i.mesh_raw),
        (i.frames, i.colmap),
        i.truth,
        (i.markers, i.truth_markers) if i.get("truth_markers") else None,
        snakemake.output[0],
        (p.samples, p.depth_trunc_m),
        scene=snakemake.wildcards.scene,
    ),
)
