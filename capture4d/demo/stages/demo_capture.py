"""Rule demo_capture: Render the demo rooms' scans and their two-phone sequences; write the sheet
and the ground truth."""

from __future__ import annotations
import logging
from pathlib import Path
from ...settings import DemoCapture
from ..capture import generate

log = logging.getLogger("capture4d")


def demo_capture(data_root: str | Path, truth_root: str | Path, settings: DemoCapture, workers: int) -> None:
    """Render the demo rooms' scans and their two-phone sequences (``settings``), their frames by
    ``workers`` processes side by side; write the sheet and the ground truth; log the summary."""
    log.info("demo capture: %s", generate(data_root, truth_root, settings, workers))
