"""Rule view_frames: upright, scaled frames and the intrinsics of the stored image."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.views.view_frames import view_frames

o, p, w = snakemake.output, snakemake.params, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: view_frames(
        p.folder, o.frames, o.view, p.scale, p.jpeg_quality, p.max_gap_frames, (w.scene, w.sequence, w.view)
    ),
)
