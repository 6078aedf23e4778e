"""Rule keypoints_2d: keypoints and a person box per raw frame of one view (every frame it recorded)."""

from _checkout import settings  # first: puts this checkout's package on the path

from capture4d.keypoints.view_keypoints import KeypointFiles, KeypointSettings, view_keypoints
from capture4d.logs import run_stage

w = snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: view_keypoints(
        KeypointFiles(**dict(snakemake.input.items())),
        settings(KeypointSettings),
        snakemake.output[0],
        where=(w.scene, w.sequence, w.view),
    ),
)
