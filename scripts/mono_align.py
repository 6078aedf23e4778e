"""Rule mono_align: the chunks chained into one frame (eq. 3-4), the metric scale from the bodies'
depths (eq. 6), body and cameras into the scan's world by the view's frames registered there."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.logs import run_stage
from capture4d.mono.align_view import MonoSettings, MonoView, align_view

i, o, w = snakemake.input, snakemake.output, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: align_view(
        files=MonoView(i.chunks, i.human, i.registration, i.view, i.sync),
        settings=settings(MonoSettings),
        outputs=(o.body, o.cameras, o.report),
        scene_name=w.scene,
        sequence=w.sequence,
        view_name=w.view,
    ),
)
