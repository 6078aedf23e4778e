"""Atomic file output and small readers shared by every stage.

Every writer goes through a temporary file in the destination folder followed by
``os.replace``, so a killed job never leaves a half-written output behind.
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np


class InputError(ValueError):
    """Bad input: the message names the file and, where known, scene, sequence and field."""


def describe(path: str | Path, scene: str | None = None, sequence: str | None = None,
             field: str | None = None) -> str:
    """A uniform prefix for error messages: 'file F (scene S, sequence Q, field X)'."""
    parts = [f"scene {scene!r}" if scene else None,
             f"sequence {sequence!r}" if sequence else None,
             f"field {field!r}" if field else None]
    where = ", ".join(p for p in parts if p)
    return f"{path}" + (f" ({where})" if where else "")


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    The temporary name keeps the final suffix so that libraries that pick a format
    from the extension (Open3D, OpenCV, numpy) write the right one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=suffix or path.suffix,
                               dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


@contextlib.contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """Yield an empty staging folder beside ``path``; on success it replaces ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        yield staging
        if path.exists():
            shutil.rmtree(path)
        os.replace(staging, path)
    finally:
        if staging.exists():
            shutil.rmtree(staging)


def write_json(path: str | Path, data: Any) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, default=_json_default) + "\n")


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def read_json(path: str | Path) -> Any:
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except json.JSONDecodeError as err:
        raise InputError(f"{path}: not valid JSON ({err})") from None


def write_npz(path: str | Path, **arrays: Any) -> None:
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **arrays)


def read_npz(path: str | Path, required: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    missing = [key for key in required if key not in arrays]
    if missing:
        raise InputError(f"{path}: missing arrays {missing}")
    return arrays


def write_image(path: str | Path, image: np.ndarray, jpeg_quality: int = 95) -> None:
    """Write an RGB uint8 image or a uint16 depth image (PNG keeps 16 bits)."""
    import cv2

    path = Path(path)
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    params = [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality] if path.suffix.lower() in (".jpg", ".jpeg") else []
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), image, params):
            raise OSError(f"{path}: OpenCV could not write the image")


def read_image(path: str | Path, scene: str | None = None, sequence: str | None = None) -> np.ndarray:
    """Read an RGB image as uint8 (H, W, 3); a clear error if missing or unreadable."""
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise InputError(f"{describe(path, scene, sequence)}: missing or unreadable image")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def read_depth(path: str | Path, scale: float, scene: str | None = None) -> np.ndarray:
    """Read a uint16 depth PNG and return metres as float32 (0 = invalid)."""
    import cv2

    depth = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if depth is None:
        raise InputError(f"{describe(path, scene)}: missing or unreadable depth image")
    if depth.dtype != np.uint16 or depth.ndim != 2:
        raise InputError(f"{describe(path, scene)}: depth must be a single-channel uint16 PNG, "
                         f"got {depth.dtype} with shape {depth.shape}")
    return depth.astype(np.float32) * scale
