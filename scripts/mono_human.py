"""Rule mono_human: SMPL per synchronised frame in one view's camera with eq. 5's weak-perspective
camera: a single-view fit to the view's 2D keypoints (built in), or a VIMO/GVHMR/4D-Humans-style
file checked and cut to the synchronised frames (import)."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.logs import run_stage
from capture4d.mono.view_human import MonoHumanFiles, MonoHumanSettings, view_human

i, w = snakemake.input, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: view_human(
        MonoHumanFiles(i.sync, i.view, i.get("keypoints"), i.get("imported")),
        snakemake.output[0],
        settings(MonoHumanSettings),
        (w.scene, w.sequence, w.view),
    ),
)
