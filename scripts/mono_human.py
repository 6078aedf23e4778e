"""Rule mono_human: SMPL per synchronised frame in one view's camera with eq. 5's weak-perspective camera."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.mono.stages.mono_human import MonoHumanFiles, mono_human
from capture4d.settings import MonoHuman

i, w = snakemake.input, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: mono_human(
        MonoHumanFiles(i.sync, i.view, i.get("keypoints"), i.get("imported")),
        snakemake.output[0],
        settings(MonoHuman),
        (w.scene, w.sequence, w.view),
    ),
)
