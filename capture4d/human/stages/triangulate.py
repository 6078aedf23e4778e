"""Rule triangulate: Swap repair, confidence-weighted DLT, robust refinement over the sequence
(reprojection, bones, time)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ...contracts import Cameras, Keypoints2D, Keypoints3D
from ...geometry import projection_matrices
from ...io import read_json
from ...settings import Triangulate
from ...views import VIEWS
from ..triangulate import KEPT, triangulate_keypoints

log = logging.getLogger("capture4d")


def triangulate(
    keypoints: list[str], cameras: list[str], sync_path: str | Path, out: str | Path, settings: Triangulate, where: str
) -> None:
    """Both views' 2D keypoints (``keypoints``, in VIEWS' order) over the synchronised interval to
    ``Keypoints3D`` (``out``) through the refined ``cameras``: swap repair, a confidence-weighted
    DLT, a robust refinement over the sequence (``triangulate.triangulate_keypoints``); ``where``
    names the sequence in the log."""
    sync = read_json(sync_path)
    observed = np.stack([Keypoints2D.load(path).synchronised(path, sync, view) for path, view in zip(keypoints, VIEWS)])
    P = np.stack([projection_matrices(c.K, c.c2w) for c in map(Cameras.load, cameras)])
    result = triangulate_keypoints(observed, P, sync["fps"], settings)
    counts = dict(zip(result["status_names"].tolist(), result["status_counts"].tolist()))
    kept = {k: v for k, v in counts.items() if k in KEPT}
    dropped = {k: v for k, v in counts.items() if k not in KEPT}
    log.info(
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
