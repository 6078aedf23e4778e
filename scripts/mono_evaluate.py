"""Rule mono_evaluate: the monocular result against the ground truth, beside the two-view result."""

import _checkout  # noqa: F401  (first: puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.mono.stages.mono_evaluate import MonoEvaluationFiles, mono_evaluate

i, w = snakemake.input, snakemake.wildcards
files = MonoEvaluationFiles(
    i.body, i.cameras, i.view, i.sync, i.truth_body, i.truth_cameras, i.two_view_body, i.two_view_cameras
)
run_stage(snakemake.log[0], lambda: mono_evaluate(files, snakemake.output[0], (w.scene, w.sequence, w.view)))
