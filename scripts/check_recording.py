"""Rule check_recording: both phones' recordings there and readable."""

import _checkout  # noqa: F401  (first: puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.views.stages.check_recording import check_recording

w = snakemake.wildcards
run_stage(snakemake.log[0], lambda: check_recording(snakemake.params.folders, snakemake.output[0], w.scene, w.sequence))
