"""Rule view_frames: upright, scaled frames and the intrinsics of the stored image."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.settings import ViewFrames
from capture4d.views.stages.view_frames import view_frames

o, w = snakemake.output, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: view_frames(snakemake.params.folder, o.frames, o.view, settings(ViewFrames), (w.scene, w.sequence, w.view)),
)
