"""Atomic file output and small readers shared by every stage.

Every writer goes through a temporary file in the destination folder followed by
``os.replace``, so a killed job never leaves a half-written output behind.
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import re
import shutil
import tempfile
import zipfile
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np


class InputError(ValueError):
    """Bad input: the message names the file and, where known, scene, sequence and field."""

    field: tuple = ()  # the config's key path, where the value came from a config (capture4d.config)


def describe(path: str | Path, scene: str | None = None, sequence: str | None = None, field: str | None = None) -> str:
    """A uniform prefix for error messages: 'file F (scene S, sequence Q, field X)'."""
    parts = [
        f"scene {scene!r}" if scene else None,
        f"sequence {sequence!r}" if sequence else None,
        f"field {field!r}" if field else None,
    ]
    where = ", ".join(p for p in parts if p)
    return f"{path}" + (f" ({where})" if where else "")


def _remove_stale(folder: Path, prefix: str, suffix: str) -> None:
    """Remove what a killed writer of the same output left (only one job writes an output at a
    time): names made by ``tempfile`` from this prefix and suffix."""
    pattern = re.compile(re.escape(prefix) + r"[a-z0-9_]{8}" + re.escape(suffix))
    for stale in folder.glob(f"{glob.escape(prefix)}*"):
        if pattern.fullmatch(stale.name):
            shutil.rmtree(stale) if stale.is_dir() else stale.unlink()


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    The temporary name keeps the final suffix so that libraries that pick a format
    from the extension (Open3D, OpenCV, numpy) write the right one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale(path.parent, f".{path.stem}.", suffix or path.suffix)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=suffix or path.suffix, dir=path.parent)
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
    _remove_stale(path.parent, f".{path.name}.", "")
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
    except UnicodeDecodeError:
        raise InputError(f"{path}: not valid JSON (not UTF-8 text)") from None
    except OSError as err:
        raise InputError(f"{path}: unreadable ({err.strerror or err})") from None


def write_npz(path: str | Path, **arrays: Any) -> None:
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **arrays)


def read_npz(path: str | Path, required: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise ValueError("a single array, not an .npz archive")
            arrays = {key: data[key] for key in data.files}
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError) as err:
        # a truncated or overwritten archive; a pickled array (refused: loading it could run code)
        raise InputError(f"{path}: not a readable .npz archive ({err})") from None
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


def _complete_jpeg(path: Path) -> bool:
    """A JPEG that starts with SOI and ends with EOI (padding aside) holds all its data."""
    with open(path, "rb") as handle:
        head = handle.read(2)
        handle.seek(max(path.stat().st_size - 64, 0))
        tail = handle.read().rstrip(b"\x00")
    return head == b"\xff\xd8" and tail.endswith(b"\xff\xd9")


def _decode(path: Path, what: str, where: str, flags: int) -> np.ndarray:
    """Decode an image completely, or raise. OpenCV fills a truncated JPEG with grey and only
    warns: it decodes a JPEG whose end marker is there; anything else goes through Pillow,
    which refuses a file that ends early."""
    import cv2
    from PIL import Image, ImageOps, UnidentifiedImageError

    try:
        if _complete_jpeg(path):
            image = cv2.imread(str(path), flags)
            if image is not None:
                return cv2.cvtColor(image, cv2.COLOR_BGR2RGB) if image.ndim == 3 else image
        with Image.open(path) as image:
            image.load()
            image = ImageOps.exif_transpose(image)  # as OpenCV's imread does
            if image.mode not in ("RGB", "L", "I;16", "I"):
                image = image.convert("RGB")
            return np.asarray(image)
    except FileNotFoundError:
        raise InputError(f"{where}: {what} not found") from None
    except UnidentifiedImageError:
        raise InputError(f"{where}: not an image file") from None
    except (OSError, SyntaxError, ValueError) as err:  # truncated or corrupt data
        raise InputError(f"{where}: corrupt or truncated {what} ({err})") from None


def read_image(
    path: str | Path, scene: str | None = None, sequence: str | None = None, size: tuple[int, int] | None = None
) -> np.ndarray:
    """Read an RGB image as uint8 (H, W, 3), decoded completely; ``size`` (width, height) is checked."""
    where = describe(path, scene, sequence)
    image = _decode(Path(path), "image", where, 1)  # cv2.IMREAD_COLOR
    if image.dtype != np.uint8:
        raise InputError(f"{where}: expected an 8-bit colour image, got {image.dtype}")
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    if size is not None and image.shape[1::-1] != tuple(size):
        raise InputError(f"{where}: image is {image.shape[1]}x{image.shape[0]}, expected {size[0]}x{size[1]}")
    return image


def read_depth(path: str | Path, scale: float, scene: str | None = None) -> np.ndarray:
    """Read a uint16 depth PNG, decoded completely, and return metres as float32 (0 = invalid)."""
    where = describe(path, scene)
    depth = _decode(Path(path), "depth image", where, -1)  # cv2.IMREAD_UNCHANGED
    if depth.dtype == np.int32 and depth.ndim == 2 and depth.min() >= 0 and depth.max() < 2**16:
        depth = depth.astype(np.uint16)  # Pillow opens some 16-bit PNGs in its 32-bit mode
    if depth.dtype != np.uint16 or depth.ndim != 2:
        raise InputError(
            f"{where}: depth must be a single-channel uint16 PNG, got {depth.dtype} with shape {depth.shape}"
        )
    return depth.astype(np.float32) * scale


def check_rigid(c2w: np.ndarray, where: str, atol: float = 1e-4) -> None:
    """Refuse a camera-to-world 4x4 whose rotation is reflected, scaled or sheared (never
    orthonormalised silently: a scaled rotation is a unit or export error upstream)."""
    rot = c2w[:3, :3]
    if not np.allclose(c2w[3], [0, 0, 0, 1], atol=atol):
        raise InputError(f"{where}: not a rigid camera-to-world transform (last row {c2w[3].tolist()})")
    det = float(np.linalg.det(rot))
    if det < 0:
        raise InputError(f"{where}: not a rotation (reflected: determinant {det:.4g})")
    if not np.allclose(rot.T @ rot, np.eye(3), atol=atol):
        raise InputError(
            f"{where}: not a rotation (scaled or sheared: determinant {det:.4g}, "
            f"R^T R differs from identity by {np.abs(rot.T @ rot - np.eye(3)).max():.3g})"
        )


def write_link(target: Path, path: Path) -> None:
    """A relative symbolic link at ``path`` to ``target``, put in place atomically."""
    with atomic_path(path) as tmp:
        tmp.unlink()
        tmp.symlink_to(os.path.relpath(target.resolve(), path.parent.resolve()))
