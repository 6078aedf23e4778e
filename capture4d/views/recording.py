"""A phone's recording folder checked before any stage reads it: every file there and readable."""

from __future__ import annotations

from pathlib import Path

from PIL import Image

from ..io import InputError, describe
from .frames import find_video, numbered_images, read_meta
from .trajectory import read_samples


def check_view_recording(view_dir: str | Path, scene: str, sequence: str) -> dict:
    """Intrinsics and trajectory read and validated, the frames found and numbered (decoding
    each frame is left to view_frames, which reads them anyway); a summary of what is there."""
    view_dir = Path(view_dir)
    meta = read_meta(view_dir, scene, sequence)
    frames, _ = read_samples(view_dir / "trajectory.json", scene, sequence)
    images = numbered_images(view_dir, scene, sequence)
    if images:
        first = next(iter(images.values()))
        try:
            with Image.open(first) as image:  # the header only: view_frames decodes and checks every frame
                size = image.size
        except OSError as err:
            raise InputError(f"{describe(first, scene, sequence)}: not a readable image ({err})") from None
        if size != (meta.width, meta.height):
            raise InputError(
                f"{describe(first, scene, sequence)}: image is {size[0]}x{size[1]}, "
                f"intrinsics.json says {meta.width}x{meta.height}"
            )
        numbers = list(images)
        source = {"images": len(numbers), "first_frame": numbers[0], "last_frame": numbers[-1]}
    else:
        source = {"video": find_video(view_dir, scene, sequence).name}
    return {
        **source,
        "width": meta.width,
        "height": meta.height,
        "fps": meta.fps,
        "trajectory_samples": len(frames),
        "trajectory_frames": [int(frames[0]), int(frames[-1])],
    }
