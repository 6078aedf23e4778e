"""Rule mono_scene: per chunk of one view's frames, cameras and depth maps in the chunk's own scale."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.mono.stages.mono_scene import MonoSceneFiles, mono_scene
from capture4d.settings import MonoScene

i, w = snakemake.input, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: mono_scene(
        MonoSceneFiles(i.view, i.sync, i.get("frames"), i.get("keypoints"), i.get("imported")),
        snakemake.output[0],
        settings(MonoScene),
        snakemake.threads,
        (w.scene, w.sequence, w.view),
    ),
)
