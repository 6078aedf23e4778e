"""Rule view_ingest: a SpectacularAI recording as the view's canonical intrinsics, trajectory and video."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.settings import ViewIngest
from capture4d.views.stages.view_ingest import view_ingest

o, w = snakemake.output, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: view_ingest(
        snakemake.input.log,
        (o.intrinsics, o.trajectory, o.video, o.report),
        settings(ViewIngest),
        (w.scene, w.sequence, w.view),
    ),
)
