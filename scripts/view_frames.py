"""Rule view_frames: upright, scaled frames and the intrinsics of the stored image."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
from pathlib import Path

from capture4d.io import InputError, atomic_dir, describe, write_image, write_json
from capture4d.logs import run_stage
from capture4d.views.frames import describe_gaps, fill_source, gaps, iter_frames, read_meta, upright, upright_intrinsics


def main():
    w, p = snakemake.wildcards, snakemake.params
    log = logging.getLogger("capture4d")
    view_dir = Path(p.folder)
    meta = read_meta(view_dir, w.scene, w.sequence)
    K, width, height = upright_intrinsics(meta, p.scale)
    recorded, filled = [], {}
    with atomic_dir(snakemake.output.frames) as staging:

        def write(frame, image):
            write_image(staging / f"{frame:06d}.jpg", image, p.jpeg_quality)

        previous = None  # (frame number, upright image) of the last recorded frame
        for number, frame in iter_frames(view_dir, w.scene, w.sequence, (meta.width, meta.height)):
            image = upright(frame, meta.rotation, (width, height))
            for missing in range(previous[0] + 1 if previous else 0, number):
                earlier = previous is not None and fill_source(missing, previous[0], number) == previous[0]
                write(missing, previous[1] if earlier else image)
                filled[missing] = previous[0] if earlier else number
            write(number, image)
            recorded.append(number)
            previous = (number, image)
        if not recorded:
            raise InputError(f"{describe(view_dir, w.scene, w.sequence)}: the view has no frames")
        holes = gaps(recorded, recorded[-1] + 1)
        longest = max((b - a + 1 for a, b in holes), default=0)
        if longest > p.max_gap_frames:
            raise InputError(
                f"{describe(view_dir, w.scene, w.sequence)}: frames {describe_gaps(holes)} are missing "
                f"({len(filled)} of {recorded[-1] + 1}; the longest gap is {longest} frames, "
                f"views.max_gap_frames allows {p.max_gap_frames})"
            )
    count = recorded[-1] + 1
    if filled:
        log.warning(
            "%s/%s %s: %d missing frames filled with their nearest recorded neighbour: %s",
            w.scene,
            w.sequence,
            w.view,
            len(filled),
            ", ".join(f"{f}<-{s}" for f, s in filled.items()),
        )
    log.info(
        "%s/%s %s: %d frames (%d recorded, %d filled), upright %dx%d",
        w.scene,
        w.sequence,
        w.view,
        count,
        len(recorded),
        len(filled),
        width,
        height,
    )
    write_json(
        snakemake.output.view,
        {
            "K": K,
            "width": width,
            "height": height,
            "fps": meta.fps,
            "frames": count,
            "rotate_upright_cw": meta.rotation,
            "scale": p.scale,
            "filled": {str(f): s for f, s in filled.items()},
        },
    )


run_stage(snakemake.log[0], main)
