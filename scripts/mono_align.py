"""Rule mono_align: the monocular chunks chained (eq. 3-4) and scaled to metres (eq. 6), body and
cameras into the scan's world by the view's frames registered there."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.mono.stages.mono_align import MonoView, mono_align
from capture4d.settings import MonoAlign

i, o, w = snakemake.input, snakemake.output, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: mono_align(
        files=MonoView(i.chunks, i.human, i.registration, i.view, i.sync),
        settings=settings(MonoAlign),
        outputs=(o.body, o.cameras, o.report),
        scene_name=w.scene,
        sequence=w.sequence,
        view_name=w.view,
    ),
)
