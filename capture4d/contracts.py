"""File contracts: what a stage's ``.npz`` holds, checked where it is written and where it is read.

Each class names what it holds (as pycolmap names ``Reconstruction``), and its ``load`` gives the
project's one-line error (:class:`capture4d.io.InputError`, naming the file and the field) for a
file that is not what it should be, rather than a shape error deep in a later stage.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Self

import numpy as np

from .io import InputError, read_npz, write_npz


class _Contract:
    """A file of named arrays (``KEYS``) that ``problem`` checks."""

    KEYS: tuple[str, ...] = ()

    def problem(self) -> tuple[str, str] | None:
        """(field, what is wrong), or None."""
        raise NotImplementedError

    def as_dict(self) -> dict[str, np.ndarray]:
        """The arrays by name, as the package's functions take them (and as the file holds them)."""
        return {key: getattr(self, key) for key in self.KEYS}

    @classmethod
    def load(cls, path: str | Path) -> Self:
        arrays = read_npz(path, cls.KEYS)
        contract = cls(**{key: arrays[key] for key in cls.KEYS})
        problem = contract.problem()
        if problem:
            raise InputError(f"{path}, field {problem[0]!r}: {problem[1]}")
        return contract

    def save(self, path: str | Path) -> None:
        """Write the arrays (atomically), after the same check as ``load``: never a bad file."""
        problem = self.problem()
        if problem:
            raise ValueError(f"{type(self).__name__} for {path}, field {problem[0]!r}: {problem[1]}")
        write_npz(path, **self.as_dict())


@dataclass(frozen=True)
class HeightMap(_Contract):
    """The highest surface (m, world Z up) over a regular grid: ``height[i, j]`` at (``x[j]``,
    ``y[i]``), NaN where no surface was hit; ``cell_m`` the grid step, ``floor_z`` the floor's
    height. Written by scene_mesh; read by the fit, contact QC, the skill plan and the replay."""

    height: np.ndarray  # (len(y), len(x)) float
    x: np.ndarray  # (nx,) cell centres, increasing by cell_m
    y: np.ndarray  # (ny,)
    cell_m: np.ndarray  # () float
    floor_z: np.ndarray  # ()

    KEYS = ("height", "x", "y", "cell_m", "floor_z")

    def problem(self) -> tuple[str, str] | None:
        """(field, what is wrong), or None."""
        for key in ("cell_m", "floor_z"):
            value = np.asarray(getattr(self, key))
            if value.shape != () or value.dtype.kind != "f" or not np.isfinite(value):
                return key, f"expected a finite number, got {value.dtype} of shape {value.shape}"
        if not self.cell_m > 0:
            return "cell_m", f"must be positive, got {float(self.cell_m)}"
        for key in ("x", "y"):
            axis = np.asarray(getattr(self, key))
            if axis.ndim != 1 or axis.dtype.kind != "f" or not len(axis) or not np.isfinite(axis).all():
                return key, f"expected finite cell centres (n,), got {axis.dtype} of shape {axis.shape}"
            if len(axis) > 1 and not np.allclose(np.diff(axis), float(self.cell_m), rtol=1e-3):
                return key, f"cell centres are not {float(self.cell_m):g} m apart"
        height = np.asarray(self.height)
        if height.dtype.kind != "f" or height.shape != (len(self.y), len(self.x)):
            return (
                "height",
                f"expected float (len(y), len(x)) = ({len(self.y)}, {len(self.x)}), "
                f"got {height.dtype} of shape {height.shape}",
            )
        if not np.isfinite(height).any():
            return "height", "no cell has a surface"
        return None


@dataclass(frozen=True)
class Cameras(_Contract):
    """One view's synchronised cameras: camera-to-world ``c2w`` (T, 4, 4; OpenCV axes, rigid) per
    synchronised frame ``frame_ids`` (T,), each the view's raw frame ``view_frame_ids`` (T,);
    intrinsics ``K`` (3, 3) of the ``width`` x ``height`` stored image; the raw frames that were
    registered into the scene (``registered_frames``). Written by refine_cameras (``cameras.npz``)
    and align_contact (``cameras_aligned.npz``)."""

    frame_ids: np.ndarray
    view_frame_ids: np.ndarray
    c2w: np.ndarray
    K: np.ndarray
    width: np.ndarray  # () int
    height: np.ndarray  # () int
    registered_frames: np.ndarray

    KEYS = ("frame_ids", "view_frame_ids", "c2w", "K", "width", "height", "registered_frames")

    def problem(self) -> tuple[str, str] | None:
        """(field, what is wrong), or None."""
        c2w, K = np.asarray(self.c2w), np.asarray(self.K)
        if c2w.ndim != 3 or c2w.shape[1:] != (4, 4) or c2w.dtype.kind != "f" or not np.isfinite(c2w).all():
            return "c2w", f"expected finite (T, 4, 4) camera-to-world matrices, got {c2w.dtype} of shape {c2w.shape}"
        rotation = c2w[:, :3, :3]
        if not (
            np.allclose(rotation @ rotation.transpose(0, 2, 1), np.eye(3), atol=1e-6)
            and np.allclose(np.linalg.det(rotation), 1, atol=1e-6)
            and np.allclose(c2w[:, 3], [0, 0, 0, 1])
        ):
            return "c2w", "not rigid (a rotation and a translation)"
        for key in ("frame_ids", "view_frame_ids"):
            ids = np.asarray(getattr(self, key))
            if ids.shape != (len(c2w),) or ids.dtype.kind not in "iu":
                return key, f"expected ({len(c2w)},) integers, got {ids.dtype} of shape {ids.shape}"
        if (
            K.shape != (3, 3)
            or not np.isfinite(K).all()
            or K[0, 0] <= 0
            or K[1, 1] <= 0
            or not np.allclose(K[2], [0, 0, 1])
        ):
            return "K", f"expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with positive focal lengths, got {K.tolist()}"
        for key in ("width", "height"):
            size = np.asarray(getattr(self, key))
            if size.shape != () or size.dtype.kind not in "iu" or size <= 0:
                return key, f"expected a positive whole number of pixels, got {size!r}"
        registered = np.asarray(self.registered_frames)
        if registered.ndim != 1 or (len(registered) and registered.dtype.kind not in "iu"):
            return (
                "registered_frames",
                f"expected raw frame numbers (n,), got {registered.dtype} of shape {registered.shape}",
            )
        return None
