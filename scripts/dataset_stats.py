"""Rule dataset_stats: Figure 3's histograms, statistics and a per-sequence table over what finished."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging

from capture4d.contracts import HeightMap
from capture4d.io import atomic_path, read_json, write_json
from capture4d.logs import run_stage
from capture4d.qc.dataset import FAILED_REASON, dataset_stats, plot_figure3, sequence_table, write_tsv
from capture4d.qc.metrics import floor_area_m2
from capture4d.qc.overview import page_html, table_html
from capture4d.views import VIEWS


def main():
    i, o, p = snakemake.input, snakemake.output, snakemake.params
    qcs = {tuple(key): read_json(path) for key, path in zip(p.sequences, i.qc)}
    floor_areas = {}
    for scene, path in zip(p.scenes, i.heightmaps):
        grid = HeightMap.load(path)
        floor_areas[scene] = floor_area_m2(grid.height, float(grid.cell_m), float(grid.floor_z))
    failed = [(scene, sequence, FAILED_REASON) for scene, sequence in p.failed_in_sheet]
    failed += [tuple(f) for f in p.failed]
    stats = dataset_stats(qcs, floor_areas, failed)
    plot_figure3(o.figure3, stats)
    columns, rows = sequence_table(stats, VIEWS)
    write_tsv(o.table, columns, rows)
    with atomic_path(o.table_html) as tmp:
        tmp.write_text(page_html("Sequences of the dataset", table_html(columns, rows)))
    write_json(o.stats, stats)
    logging.getLogger("capture4d").info(
        "dataset: %d sequences in %d scenes, %d failed, %d with warnings",
        stats["sequences"],
        stats["scenes"],
        len(stats["failed"]),
        len(stats["warned"]),
    )


run_stage(snakemake.log[0], main)
