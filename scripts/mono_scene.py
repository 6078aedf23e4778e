"""Rule mono_scene: per chunk of one view's frames, cameras and depth maps in the chunk's own scale:
structure from motion with pycolmap (built in), or a GPU model's chunk files checked and copied (import)."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
from pathlib import Path

import numpy as np

from capture4d.contracts import Keypoints2D
from capture4d.io import InputError, atomic_dir, read_json
from capture4d.logs import run_stage
from capture4d.mono.formats import read_scene_chunk, write_scene_chunk
from capture4d.mono.sfm import reconstruct_chunks
from capture4d.views.register import person_region


def built_in(out: Path, view: dict, start: int, frames: int) -> None:
    """pycolmap on every ``stride``-th synchronised frame, in chunks of ``chunk_size`` of them."""
    p, w = snakemake.params, snakemake.wildcards
    keyframes = start + np.arange(0, frames, p.stride)
    detections = Keypoints2D.load(snakemake.input.keypoints)
    masks = detections.masks
    shape = (view["height"], view["width"])
    paths = {int(f): Path(snakemake.input.frames) / f"{f:06d}.jpg" for f in keyframes}
    try:
        chunks = reconstruct_chunks(
            paths,
            lambda f: person_region(shape, detections.boxes[f], None if masks is None else masks[f]),
            np.asarray(view["K"]),
            (view["width"], view["height"]),
            p.chunk_size,
            p.chunk_overlap,
            snakemake.threads,
            p.max_features,
            p.cell_px,
        )
    except RuntimeError as err:
        raise InputError(
            f"{snakemake.input.frames} (scene {w.scene!r}, sequence {w.sequence!r}), monocular chunks: {err}"
        ) from None
    for k, chunk in enumerate(chunks):
        write_scene_chunk(out / f"chunk_{k:03d}.npz", chunk)


def imported(out: Path) -> None:
    """The chunk files of a GPU run, each checked (a bad one names its file and field), then copied."""
    w = snakemake.wildcards
    files = snakemake.input.imported
    for k, path in enumerate(sorted([files] if isinstance(files, str) else files)):
        write_scene_chunk(out / f"chunk_{k:03d}.npz", read_scene_chunk(path, w.scene, w.sequence))


def main():
    view, sync = read_json(snakemake.input.view), read_json(snakemake.input.sync)
    start, frames = int(sync["start"][snakemake.wildcards.view]), int(sync["frames"])
    with atomic_dir(snakemake.output[0]) as out:
        if snakemake.params.backend == "import":
            imported(Path(out))
        else:
            built_in(Path(out), view, start, frames)


run_stage(snakemake.log[0], main)
