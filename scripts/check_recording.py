"""Rule check_recording: both phones' recording folders are complete and readable."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.views.recording import check_recordings

w = snakemake.wildcards
run_stage(
    snakemake.log[0], lambda: check_recordings(snakemake.params.folders, snakemake.output[0], w.scene, w.sequence)
)
