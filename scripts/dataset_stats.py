"""Rule dataset_stats: Figure 3, the dataset's statistics and its table of sequences."""

import _checkout  # noqa: F401  (first: puts this checkout's package on the path)

from capture4d.logs import run_stage
from capture4d.qc.stages.dataset_stats import dataset_stats

i, o, p = snakemake.input, snakemake.output, snakemake.params
run_stage(
    snakemake.log[0],
    lambda: dataset_stats(
        {tuple(key): path for key, path in zip(p.sequences, i.qc)},
        dict(zip(p.scenes, i.heightmaps)),
        (p.failed_in_sheet, p.failed),
        (o.stats, o.figure3, o.table, o.table_html),
    ),
)
