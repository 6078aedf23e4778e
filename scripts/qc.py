"""Rule qc: one sequence's QC figures, numbers with pass/warn checks, and its overview page."""

from _checkout import settings  # first: puts this checkout's package on the path, sizes the thread pools

from capture4d.logs import run_stage
from capture4d.qc.stages.qc import QCFiles, qc
from capture4d.settings import Qc

w = snakemake.wildcards
run_stage(
    snakemake.log[0],
    lambda: qc(
        QCFiles(**dict(snakemake.input.items())),
        dict(snakemake.output.items()),
        settings(Qc),
        name=f"{w.scene}/{w.sequence}",
    ),
)
