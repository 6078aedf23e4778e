"""Per-phone views: frames upright, the phone's trajectory, synchronisation."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import InputError, read_npz

VIEWS = ("v1", "v2")  # the two phones of a sequence


def read_synchronised(path: str | Path, keys: tuple[str, ...], sync: dict, view: str) -> dict[str, np.ndarray]:
    """The per-frame arrays ``keys`` of the .npz at ``path`` (row f is raw frame f of ``view``,
    as keypoints_2d, register_views and the ground truth write them), cut to the synchronised
    interval of ``sync`` (sync.json's ``start`` and ``frames``): row i is synchronised frame i."""
    data = read_npz(path, keys)
    start, count = int(sync["start"][view]), int(sync["frames"])
    for key in keys:
        if len(data[key]) < start + count:
            raise InputError(
                f"{path}, field {key!r}: {len(data[key])} frames of {view}, the synchronised "
                f"interval needs frames {start} to {start + count - 1}"
            )
    return {key: data[key][start : start + count] for key in keys}
