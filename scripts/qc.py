"""Rule qc: one sequence's QC figures, numbers with pass/warn checks, and its overview page."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.qc.qc_sequence import QCFiles, qc_sequence

p, w = snakemake.params, snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: qc_sequence(
        QCFiles(**dict(snakemake.input.items())),
        dict(snakemake.output.items()),
        p.thresholds,
        p.stance,
        name=f"{w.scene}/{w.sequence}",
    ),
)
