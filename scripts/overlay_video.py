"""Rule overlay_video: both views side by side with the fitted body drawn in, as an H.264 MP4."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.qc.stages.overlay_video import overlay_video
from capture4d.settings import OverlayVideo

i, w = snakemake.input, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: overlay_video(
        i.body,
        (i.frames, i.cameras, i.keypoints),
        i.sync,
        snakemake.output[0],
        settings(OverlayVideo),
        where=(w.scene, w.sequence),
        threads=snakemake.threads,
    ),
)
