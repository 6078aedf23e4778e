"""Rule refine_cameras: both phones' cameras refined together over the synchronised frames."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.settings import RefineCameras
from capture4d.views.stages.refine_cameras import refine_cameras

i, o, w = snakemake.input, snakemake.output, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: refine_cameras(
        (i.fits, i.keypoints, i.views),
        i.sync,
        (o.cameras, o.report),
        settings(RefineCameras),
        where=f"{w.scene}/{w.sequence}",
    ),
)
