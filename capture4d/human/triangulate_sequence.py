"""The triangulate stage: both views' 2D keypoints over the synchronised interval to ``Keypoints3D``
through the refined cameras (``capture4d.human.triangulate``)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..contracts import Cameras, Keypoints2D, Keypoints3D
from ..geometry import projection_matrices
from ..io import read_json
from ..views import VIEWS
from .triangulate import KEPT, Settings, triangulate


def triangulate_sequence(
    keypoints: list[str], cameras: list[str], sync_path: str | Path, out: str | Path, settings: Settings, where: str
) -> None:
    """Triangulate the views' ``keypoints`` (in VIEWS' order) seen by ``cameras`` and write ``out``;
    ``where`` names the sequence in the log."""
    sync = read_json(sync_path)
    observed = np.stack([Keypoints2D.load(path).synchronised(path, sync, view) for path, view in zip(keypoints, VIEWS)])
    P = np.stack([projection_matrices(c.K, c.c2w) for c in map(Cameras.load, cameras)])
    result = triangulate(observed, P, sync["fps"], settings)
    counts = dict(zip(result["status_names"].tolist(), result["status_counts"].tolist()))
    kept = {k: v for k, v in counts.items() if k in KEPT}
    dropped = {k: v for k, v in counts.items() if k not in KEPT}
    logging.getLogger("capture4d").info(
        "%s: %d of %d joint-frames kept %s, dropped %s; %d view-frames had left/right swapped; "
        "refinement %s after %d iterations; views' median residual %s px",
        where,
        sum(kept.values()),
        sum(counts.values()),
        kept,
        dropped,
        int(result["swapped"].sum()),
        "converged" if result["converged"] else "stopped",
        result["iterations"],
        np.round(result["view_offset_px"], 1).tolist(),
    )
    stored = set(Keypoints3D.KEYS) - {"frame_ids", "keypoints2d"}
    Keypoints3D(
        frame_ids=np.arange(len(result["joints"])),
        keypoints2d=result["keypoints"],
        **{key: result[key] for key in stored},
    ).save(out)
