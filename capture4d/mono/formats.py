"""The files the monocular baseline's estimators hand over: what a GPU run elsewhere writes
for ``import``, and what the built-in CPU backends write. Frames are numbered as the view's own
(raw) frames, ``frames/NNNNNN.jpg``; the rules keep those of the synchronised interval (from the
view's ``start`` in sync.json).

Scene, one ``chunk_NNN.npz`` per chunk (a pi3 / VGGT / DUSt3R-style run over that chunk):

- ``frame_ids`` (N,) int: the chunk's frames;
- ``c2w`` (N, 4, 4): camera-to-world in the chunk's own frame and arbitrary scale, OpenCV axes
  (x right, y down, z forward); OpenGL-axes poses are ``c2w @ diag(1, -1, -1, 1)``;
- ``K`` (3, 3): intrinsics of the image as stored, first pixel's centre at (0, 0);
  ``image_size`` (2,) int: its width and height;
- ``depth`` (N, h, w): depth along the camera's z in the chunk's units (a local point map's
  z), at any resolution covering the whole image; 0 or NaN where there is none;
- ``confidence`` (N, h, w) in [0, 1]: the model's confidence (0: unusable).

Human, one ``human.npz`` per view (VIMO / GVHMR / 4D-Humans-style, per frame):

- ``frame_ids`` (T,) int; ``valid`` (T,) bool (optional: frames without a person are False);
- ``global_orient`` (T, 3) axis-angle, SMPL's canonical body into the camera's frame (OpenCV axes);
- ``body_pose`` (T, 23, 3) or (T, 69) axis-angle; ``betas`` (10,) or (T, 10);
- ``cam`` (T, 3): the weak-perspective camera of eq. 5, (s, tx, ty) in pixels of the stored
  image: a vertex at camera-frame (x, y) of the body posed with zero translation lands at
  pixel s (x, y) + (tx, ty), with s = fx / z for the pelvis depth z;
- ``K`` (3, 3): the intrinsics the camera refers to.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..body.skeleton import NUM_BETAS, NUM_JOINTS
from ..io import InputError, check_rigid, describe, read_npz, write_npz
from .align import ChunkScene

SCENE_KEYS = ("frame_ids", "c2w", "K", "image_size", "depth", "confidence")
HUMAN_KEYS = ("frame_ids", "global_orient", "body_pose", "betas", "cam", "K")


def _field(arrays: dict, key: str, shape: tuple, path, where: dict, dtype=float) -> np.ndarray:
    """``arrays[key]`` checked against ``shape`` (None: any length), finite, as ``dtype``."""
    value = np.asarray(arrays[key])
    if value.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, value.shape)):
        want = " x ".join("N" if n is None else str(n) for n in shape)
        raise InputError(f"{describe(path, field=key, **where)}: expected shape ({want}), got {value.shape}")
    if not np.issubdtype(value.dtype, np.number) and value.dtype != bool:
        raise InputError(f"{describe(path, field=key, **where)}: expected numbers, got {value.dtype}")
    return value.astype(dtype)


def _frame_ids(arrays: dict, path, where: dict) -> np.ndarray:
    ids = _field(arrays, "frame_ids", (None,), path, where)
    if not len(ids) or np.any(ids != np.round(ids)) or np.any(ids < 0) or np.any(np.diff(ids) <= 0):
        raise InputError(
            f"{describe(path, field='frame_ids', **where)}: expected increasing whole frame numbers from 0"
        )
    return ids.astype(int)


def _finite(value: np.ndarray, key: str, path, where: dict) -> None:
    if not np.all(np.isfinite(value)):
        raise InputError(f"{describe(path, field=key, **where)}: not finite")


def read_scene_chunk(path: str | Path, scene: str | None = None, sequence: str | None = None) -> ChunkScene:
    where = {"scene": scene, "sequence": sequence}
    arrays = read_npz(path, SCENE_KEYS)
    ids = _frame_ids(arrays, path, where)
    n = len(ids)
    c2w = _field(arrays, "c2w", (n, 4, 4), path, where)
    _finite(c2w, "c2w", path, where)
    for i, pose in enumerate(c2w):
        check_rigid(pose, describe(path, field=f"c2w[{i}]", **where))
    K = _field(arrays, "K", (3, 3), path, where)
    size = _field(arrays, "image_size", (2,), path, where, int)
    depth = _field(arrays, "depth", (n, None, None), path, where)
    confidence = _field(arrays, "confidence", depth.shape, path, where)
    _finite(K, "K", path, where)
    if K[0, 0] <= 0 or K[1, 1] <= 0 or np.any(size <= 0):
        raise InputError(f"{describe(path, field='K', **where)}: focal lengths and image size must be positive")
    if np.any(confidence < 0) or np.any(confidence > 1) or not np.all(np.isfinite(confidence)):
        raise InputError(f"{describe(path, field='confidence', **where)}: expected values in [0, 1]")
    usable = np.isfinite(depth) & (depth > 0)
    return ChunkScene(
        ids, c2w, K, (int(size[0]), int(size[1])), np.where(usable, depth, 0.0), np.where(usable, confidence, 0.0)
    )


def write_scene_chunk(path: str | Path, chunk: ChunkScene) -> None:
    write_npz(
        path,
        frame_ids=chunk.frame_ids,
        c2w=chunk.c2w,
        K=chunk.K,
        image_size=np.asarray(chunk.image_size),
        depth=chunk.depth.astype(np.float32),
        confidence=chunk.confidence.astype(np.float32),
    )


def read_human(path: str | Path, scene: str | None = None, sequence: str | None = None) -> dict[str, np.ndarray]:
    where = {"scene": scene, "sequence": sequence}
    arrays = read_npz(path, HUMAN_KEYS)
    ids = _frame_ids(arrays, path, where)
    n = len(ids)
    pose = np.asarray(arrays["body_pose"])
    if pose.ndim == 2 and pose.shape[1:] == ((NUM_JOINTS - 1) * 3,):
        arrays["body_pose"] = pose.reshape(len(pose), NUM_JOINTS - 1, 3)
    betas = np.asarray(arrays["betas"])
    out = {
        "frame_ids": ids,
        "global_orient": _field(arrays, "global_orient", (n, 3), path, where),
        "body_pose": _field(arrays, "body_pose", (n, NUM_JOINTS - 1, 3), path, where),
        "betas": _field(arrays, "betas", (NUM_BETAS,) if betas.ndim == 1 else (n, NUM_BETAS), path, where),
        "cam": _field(arrays, "cam", (n, 3), path, where),
        "K": _field(arrays, "K", (3, 3), path, where),
        "valid": (_field(arrays, "valid", (n,), path, where, bool) if "valid" in arrays else np.ones(n, bool)),
    }
    for key in ("global_orient", "body_pose", "betas", "cam", "K"):
        _finite(out[key][out["valid"]] if key in ("global_orient", "body_pose", "cam") else out[key], key, path, where)
    if np.any(out["cam"][out["valid"], 0] <= 0):
        raise InputError(f"{describe(path, field='cam', **where)}: the weak-perspective scale s must be positive")
    return out


def write_human(path: str | Path, human: dict[str, np.ndarray], **extra: np.ndarray) -> None:
    write_npz(path, **{key: human[key] for key in (*HUMAN_KEYS, "valid")}, **extra)
