"""Rule mono_scene: per chunk of one view's frames, cameras and depth maps in the chunk's own scale:
structure from motion with pycolmap (built in), or a GPU model's chunk files checked and copied (import)."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.logs import run_stage
from capture4d.mono.scene_chunks import MonoSceneFiles, MonoSceneSettings, scene_chunks

i, w = snakemake.input, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: scene_chunks(
        MonoSceneFiles(i.view, i.sync, i.get("frames"), i.get("keypoints"), i.get("imported")),
        snakemake.output[0],
        settings(MonoSceneSettings),
        snakemake.threads,
        (w.scene, w.sequence, w.view),
    ),
)
