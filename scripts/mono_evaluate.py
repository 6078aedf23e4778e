"""Rule mono_evaluate: the monocular body and cameras against ground truth (the two-view branch's metrics)."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.mono.evaluate_view import MonoEvaluationFiles, evaluate_view

i, w = snakemake.input, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: evaluate_view(
        MonoEvaluationFiles(i.body, i.cameras, i.view, i.sync, i.truth_body, i.truth_cameras),
        snakemake.output[0],
        (w.scene, w.sequence, w.view),
    ),
)
