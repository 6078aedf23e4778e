"""Rule check_recording: Both phones' recordings are there and readable (intrinsics, trajectory,
frames), checked in a rule of its own so that a sequence with a missing or bad file fails alone
under --keep-going."""

from __future__ import annotations

import logging
from pathlib import Path

from ...io import (
    write_json,
)
from ..recording import check_view_recording

log = logging.getLogger("capture4d")


def check_recording(folders: dict[str, str], out: str | Path, scene: str, sequence: str) -> None:
    """Every view's recording folder (``folders``: view -> folder)
    checked, and their summaries written to ``out`` (JSON, by view)."""
    summary = {view: check_view_recording(folder, scene, sequence) for view, folder in folders.items()}
    log.info("%s/%s: recording %s", scene, sequence, summary)
    write_json(out, summary)
