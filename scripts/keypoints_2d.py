"""Rule keypoints_2d: one view's 2D keypoints (and person boxes) per raw frame."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.keypoints.stages.keypoints_2d import KeypointFiles, keypoints_2d
from capture4d.logs import run_stage
from capture4d.settings import KeypointDetector

w = snakemake.wildcards
files = KeypointFiles(**dict(snakemake.input.items()), phone_folder=snakemake.params.phone_folder)
run_stage(
    snakemake.log[0],
    lambda: keypoints_2d(files, settings(KeypointDetector), snakemake.output[0], (w.scene, w.sequence, w.view)),
)
