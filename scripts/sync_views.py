"""Rule sync_views: the common interval of both views; two independent proposals for the start indices."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.logs import run_stage
from capture4d.views.sync_views import SyncSettings, SyncViews, sync_views

i, o, p, w = snakemake.input, snakemake.output, snakemake.params, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: sync_views(
        SyncViews(i.frames, i.views, i.keypoints, i.registrations),
        p.starts,
        settings(SyncSettings),
        (o.sync, o.plot, snakemake.log.evidence),
        (p.sheet, w.scene, w.sequence),
    ),
)
