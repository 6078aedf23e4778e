"""Rule sync_views: both views cut to their common interval; both start indices proposed."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.settings import SyncViews
from capture4d.views.stages.sync_views import SyncFiles, sync_views

i, o, p, w = snakemake.input, snakemake.output, snakemake.params, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: sync_views(
        SyncFiles(i.frames, i.views, i.keypoints, i.registrations),
        p.starts,
        settings(SyncViews),
        (o.sync, o.plot, snakemake.log.evidence),
        (p.sheet, w.scene, w.sequence),
    ),
)
