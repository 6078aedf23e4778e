"""Rule demo_capture: Render the demo rooms' scans and their two-phone sequences; write the sheet
and the ground truth."""

from __future__ import annotations

import logging
from dataclasses import asdict
from pathlib import Path

from ...io import write_json
from ...settings import DemoCapture
from ...sheet import write_sequences
from ..capture import generate

log = logging.getLogger("capture4d")


def demo_capture(
    roots: tuple[str | Path, str | Path],
    outputs: tuple[str | Path, str | Path],
    settings: DemoCapture,
    workers: int,
    code: str,
) -> None:
    """Render the demo rooms' scans and their two-phone sequences (``settings``) into the data and
    ground-truth folders (``roots``), their frames by ``workers`` processes side by side. Writes
    ``outputs``: the sheet and, last, the demo's manifest (what it generated, from which settings),
    which the rules that read the sheet or look into the data wait for; ``code`` is the
    generator's code fingerprint, recorded in the manifest with the settings."""
    data_root, truth_root = roots
    rows, summary = generate(data_root, truth_root, settings, workers)
    sheet, manifest = outputs
    write_sequences(sheet, rows)
    log.info("demo capture: %s", summary)
    write_json(
        manifest,
        {
            "settings": asdict(settings),
            "code": code,
            "sheet": str(sheet),
            "sequences": [[row["scene"], row["sequence"]] for row in rows],
            "summary": summary,
        },
    )
