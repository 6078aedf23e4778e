"""Rule view_ingest: a SpectacularAI recording as the view's canonical intrinsics, trajectory and video."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.views.ingest_view import ingest_view

o, w = snakemake.output, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: ingest_view(
        snakemake.input.log,
        (o.intrinsics, o.trajectory, o.video, o.report),
        snakemake.params.min_tracked_ratio,
        (w.scene, w.sequence, w.view),
    ),
)
