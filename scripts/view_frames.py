"""Rule view_frames: upright, scaled frames and the intrinsics of the stored image."""
import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
from pathlib import Path

from capture4d.io import InputError, atomic_dir, write_image, write_json
from capture4d.logs import run_stage
from capture4d.views.frames import iter_frames, read_meta, upright, upright_intrinsics


def main():
    w = snakemake.wildcards
    view_dir = Path(snakemake.input.intrinsics).parent
    meta = read_meta(view_dir, w.scene, w.sequence)
    K, width, height = upright_intrinsics(meta, snakemake.params.scale)
    with atomic_dir(snakemake.output.frames) as staging:
        count = 0
        for count, frame in enumerate(iter_frames(view_dir, w.scene, w.sequence), start=1):
            write_image(staging / f"{count - 1:06d}.jpg", upright(frame, meta.rotation, (width, height)),
                        snakemake.params.jpeg_quality)
        if count == 0:
            raise InputError(f"{view_dir} (scene {w.scene!r}, sequence {w.sequence!r}): the view has no frames")
    logging.getLogger("capture4d").info("%s/%s %s: %d frames, upright %dx%d", w.scene, w.sequence, w.view, count,
                                        width, height)
    write_json(snakemake.output.view, {"K": K, "width": width, "height": height, "fps": meta.fps,
                                       "frames": count, "rotate_upright_cw": meta.rotation,
                                       "scale": snakemake.params.scale})


run_stage(snakemake.log[0], main)
