"""Rule evaluate: the sequence's final cameras, keypoints and body against the ground truth."""

import _checkout  # noqa: F401  (first: puts this checkout's package on the path)

from capture4d.human.stages.evaluate import ViewFiles, evaluate
from capture4d.logs import run_stage

i, w = snakemake.input, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: evaluate(
        i.body,
        i.keypoints3d,
        [ViewFiles(*files) for files in zip(i.cameras, i.truth_cameras, i.views, i.keypoints)],
        i.sync,
        i.truth_body,
        i.truth_sync,
        i.get("monocular"),
        snakemake.output[0],
        where=f"{w.scene}/{w.sequence}",
    ),
)
