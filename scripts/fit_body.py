"""Rule fit_body: SMPL parameters over the sequence in the scene's world, and the fit's report."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.human.stages.fit_body import fit_body
from capture4d.logs import run_stage
from capture4d.settings import FitBody

i, o, w = snakemake.input, snakemake.output, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: fit_body(
        i.keypoints3d,
        i.cameras,
        i.heightmap,
        i.sync,
        o.body,
        o.report,
        settings(FitBody),
        where=f"{w.scene}/{w.sequence}",
    ),
)
