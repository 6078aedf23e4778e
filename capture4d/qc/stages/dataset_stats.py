"""Rule dataset_stats: Figure 3's histograms over the sequences that finished, their statistics,
and a table with the failed ones (the sheet's, and those whose inputs are missing or whose last
run failed, with the reason)."""

from __future__ import annotations

import logging
from pathlib import Path

from ...contracts import HeightMap
from ...io import atomic_path, read_json, write_json
from ...views import VIEWS
from ..dataset import FAILED_REASON, dataset_statistics, plot_figure3, sequence_table, write_tsv
from ..metrics import floor_area_m2
from ..overview import page_html, table_html

log = logging.getLogger("capture4d")


def dataset_stats(
    qc: dict[tuple[str, str], str],
    heightmaps: dict[str, str],
    failed: tuple[list, list],
    outputs: tuple[str | Path, str | Path, str | Path, str | Path],
) -> None:
    """Figure 3's histograms, the statistics and a per-sequence table over the sequences that
    finished (``qc.dataset``), with the failed ones and why. ``qc``: each finished (scene,
    sequence)'s qc.json; ``heightmaps``: each scene's; ``failed``: (scene, sequence) pairs the sheet
    marks failed, and (scene, sequence, reason) of those that failed here; ``outputs``: stats.json,
    Figure 3, the table as TSV and as HTML."""
    qcs = {key: read_json(path) for key, path in qc.items()}
    floor_areas = {}
    for scene, path in heightmaps.items():
        grid = HeightMap.load(path)
        floor_areas[scene] = floor_area_m2(grid.height, float(grid.cell_m), float(grid.floor_z))
    in_sheet, here = failed
    stats = dataset_statistics(
        qcs, floor_areas, [(s, q, FAILED_REASON) for s, q in in_sheet] + [tuple(f) for f in here]
    )
    stats_out, figure3, table, table_page = outputs
    plot_figure3(figure3, stats)
    columns, rows = sequence_table(stats, VIEWS)
    write_tsv(table, columns, rows)
    with atomic_path(table_page) as tmp:
        tmp.write_text(page_html("Sequences of the dataset", table_html(columns, rows)))
    write_json(stats_out, stats)
    log.info(
        "dataset: %d sequences in %d scenes, %d failed, %d with warnings",
        stats["sequences"],
        stats["scenes"],
        len(stats["failed"]),
        len(stats["warned"]),
    )
