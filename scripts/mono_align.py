"""Rule mono_align: the chunks chained into one frame (eq. 3-4), the metric scale from the bodies'
depths (eq. 6), body and cameras into the scan's world by the view's frames registered there."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.mono.align_view import MonoSettings, MonoView, align_view

i, o, p, w = snakemake.input, snakemake.output, snakemake.params, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: align_view(
        MonoView(i.chunks, i.human, i.registration, i.view, i.sync),
        MonoSettings(**{key: value for key, value in p.items() if key != "code"}),
        (o.body, o.cameras, o.report),
        w.scene,
        w.sequence,
        w.view,
    ),
)
