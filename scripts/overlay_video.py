"""Rule overlay_video: the aligned body, its skeleton and the 2D keypoints drawn into both views."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.logs import run_stage
from capture4d.qc.overlay_sequence import OverlaySettings, overlay_sequence

i, w = snakemake.input, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: overlay_sequence(
        i.body,
        (i.frames, i.cameras, i.keypoints),
        i.sync,
        snakemake.output[0],
        settings(OverlaySettings),
        where=(w.scene, w.sequence),
        threads=snakemake.threads,
    ),
)
