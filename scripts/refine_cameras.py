"""Rule refine_cameras: both phones' cameras in the scene world, refined together."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.views.refine_views import refine_views

i, o, p, w = snakemake.input, snakemake.output, snakemake.params, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: refine_views(
        (i.fits, i.keypoints, i.views),
        i.sync,
        (o.cameras, o.report),
        (p.smoothness, p.human_weight, p.min_conf),
        where=f"{w.scene}/{w.sequence}",
    ),
)
