"""Rule mono_scene: Per chunk of the view's frames: cameras and depth maps in the chunk's own scale
(pycolmap, or imported)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...contracts import Keypoints2D
from ...io import InputError, atomic_dir, read_json
from ...settings import MonoScene
from ...views.absolute_pose import person_region
from ..formats import read_scene_chunk, write_scene_chunk
from ..sfm import reconstruct_chunks


@dataclass(frozen=True)
class MonoSceneFiles:
    """view.json and sync.json; the built-in backend's frames folder and keypoints.npz (the person
    masked out), or the import backend's chunk files (one path or several)."""

    view: str | Path
    sync: str | Path
    frames: str | Path | None = None
    keypoints: str | Path | None = None
    imported: str | Sequence[str] | None = None


def _scene_built_in(
    out: Path,
    files: MonoSceneFiles,
    view: dict,
    span: tuple[int, int],
    s: MonoScene,
    threads: int,
    where: tuple,
) -> None:
    """pycolmap on every ``stride``-th synchronised frame (``span``: the first and how many), in
    chunks of ``chunk.size`` of them."""
    start, frames = span
    assert files.frames is not None and files.keypoints is not None  # the built-in backend's inputs
    keyframes = start + np.arange(0, frames, s.stride)
    detections = Keypoints2D.load(files.keypoints)
    masks = detections.masks
    shape = (view["height"], view["width"])
    paths = {int(f): Path(files.frames) / f"{f:06d}.jpg" for f in keyframes}
    try:
        chunks = reconstruct_chunks(
            paths,
            lambda f: person_region(shape, detections.boxes[f], None if masks is None else masks[f]),
            np.asarray(view["K"]),
            (view["width"], view["height"]),
            s.chunk.size,
            s.chunk.overlap,
            threads,
            s.max_features,
            s.cell_px,
        )
    except RuntimeError as err:
        raise InputError(
            f"{files.frames} (scene {where[0]!r}, sequence {where[1]!r}), monocular chunks: {err}"
        ) from None
    for k, chunk in enumerate(chunks):
        write_scene_chunk(out / f"chunk_{k:03d}.npz", chunk)


def _scene_imported(out: Path, files: str | Sequence[str] | None, where: tuple) -> None:
    """The chunk files of a GPU run, each checked (a bad one names its file and field), then copied."""
    assert files is not None  # the import backend's input
    for k, path in enumerate(sorted([files] if isinstance(files, str) else files)):
        write_scene_chunk(out / f"chunk_{k:03d}.npz", read_scene_chunk(path, where[0], where[1]))


def mono_scene(files: MonoSceneFiles, out: str | Path, s: MonoScene, threads: int, where: tuple[str, str, str]) -> None:
    """Per chunk of the view's frames, cameras and depth maps in the chunk's own scale: structure
    from motion with pycolmap (``sfm``), or a GPU model's chunk files checked and copied (``import``).
    Write the view's chunks (chunk_000.npz, ...) into the folder ``out``, put in place whole;
    ``where``: (scene, sequence, view)."""
    view, sync = read_json(files.view), read_json(files.sync)
    start, frames = int(sync["start"][where[2]]), int(sync["frames"])
    with atomic_dir(out) as staged:
        if s.backend == "import":
            _scene_imported(staged, files.imported, where)
        else:
            _scene_built_in(staged, files, view, (start, frames), s, threads, where)
