"""Rule register_views: frames into the scene's sparse model; the phone trajectory fitted to them,
a camera per raw frame of the view (synchronisation comes after, from these cameras too)."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.settings import RegisterViews
from capture4d.views.stages.register_views import register_views

i, o, w = snakemake.input, snakemake.output, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: register_views(
        (i.model, i.database),
        {key: i[key] for key in ("frames", "view", "trajectory", "keypoints")},
        (o.fit, o.report),
        settings(RegisterViews),
        snakemake.threads,
        (w.scene, w.sequence, w.view),
    ),
)
