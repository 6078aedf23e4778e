"""Rule dataset_stats: Figure 3's histograms, statistics and a per-sequence table over what finished."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.qc.dataset_report import dataset_report

i, o, p = snakemake.input, snakemake.output, snakemake.params
run_stage(
    snakemake.log[0],
    lambda: dataset_report(
        {tuple(key): path for key, path in zip(p.sequences, i.qc)},
        dict(zip(p.scenes, i.heightmaps)),
        (p.failed_in_sheet, p.failed),
        (o.stats, o.figure3, o.table, o.table_html),
    ),
)
