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

from .body.skeleton import KEYPOINTS, NUM_BETAS, NUM_JOINTS
from .io import InputError, read_npz, write_npz

# Positions are in metres: a body or a frame of keypoints wider than this is in other units.
MAX_BODY_EXTENT_M = 3.0


class _Contract:
    """A file of named arrays (``KEYS``, and ``OPTIONAL`` ones that are None where absent) that
    ``problem`` checks."""

    KEYS: tuple[str, ...] = ()
    OPTIONAL: tuple[str, ...] = ()

    def problem(self) -> tuple[str, str] | None:
        """(field, what is wrong), or None."""
        raise NotImplementedError

    def as_dict(self) -> dict[str, np.ndarray]:
        """The arrays by name, as the package's functions take them (and as the file holds them)."""
        present = [key for key in self.OPTIONAL if getattr(self, key) is not None]
        return {key: getattr(self, key) for key in (*self.KEYS, *present)}

    @classmethod
    def load(cls, path: str | Path) -> Self:
        arrays = read_npz(path, cls.KEYS)
        contract = cls(**{key: arrays[key] for key in (*cls.KEYS, *cls.OPTIONAL) if key in arrays})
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


def _array_problem(
    key: str, value: np.ndarray | None, shape: tuple, kinds: str, what: str, nan_ok: bool = False
) -> tuple[str, str] | None:
    """(key, what is wrong) where ``value`` is not an array of ``shape`` (None: any length) with a
    dtype kind in ``kinds``, floats finite (or NaN, where ``nan_ok``)."""
    array = np.asarray(value)
    fits = array.ndim == len(shape) and all(n is None or n == m for n, m in zip(shape, array.shape))
    fits = fits and array.dtype.kind in kinds
    if fits and array.dtype.kind == "f":
        fits = bool(np.isfinite(array[~np.isnan(array)] if nan_ok else array).all())
    if fits:
        return None
    expected = "(" + ", ".join("n" if n is None else str(n) for n in shape) + ("," if len(shape) == 1 else "") + ")"
    return key, f"expected {what} {expected}, got {array.dtype} of shape {array.shape}"


def _first(*problems: tuple[str, str] | None) -> tuple[str, str] | None:
    return next((p for p in problems if p), None)


def _extent_problem(key: str, points: np.ndarray) -> tuple[str, str] | None:
    """(key, ...) where the median frame's points (T, J, 3; NaN where none) spread wider than a
    body does in metres (one bad frame does not move the median)."""
    seen = np.isfinite(points).all(-1).any(-1)
    if not seen.any():
        return None
    spread = float(np.median(np.nanmax(points[seen], 1) - np.nanmin(points[seen], 1), 0).max())
    if spread > MAX_BODY_EXTENT_M:
        return key, f"the median frame's points spread over {spread:.1f}: not a body in metres"
    return None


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


@dataclass(frozen=True)
class Body(_Contract):
    """An SMPL body per frame in the scene's world (m, radians): axis-angle ``global_orient`` (T, 3) and
    ``body_pose`` (T, 23, 3), shape ``betas`` (10,), ``transl`` (T, 3); posed ``joints`` (T, 24, 3),
    ``keypoints`` (T, 23, 3; capture4d.body.skeleton.KEYPOINTS) and ``feet`` (T, 4, 3: left heel, left toe,
    right heel, right toe); ``frame_ids`` (T,) synchronised frames; the fit's foot ``contact`` (T, 4)
    where known. Written by fit_body (``body.npz``), align_contact (``body_aligned.npz``) and the
    synthetic capture's ground truth."""

    global_orient: np.ndarray
    body_pose: np.ndarray
    betas: np.ndarray
    transl: np.ndarray
    joints: np.ndarray
    keypoints: np.ndarray
    feet: np.ndarray
    frame_ids: np.ndarray
    contact: np.ndarray | None = None

    KEYS = ("global_orient", "body_pose", "betas", "transl", "joints", "keypoints", "feet", "frame_ids")
    OPTIONAL = ("contact",)
    SMPL = ("global_orient", "body_pose", "betas", "transl")  # what the body model poses

    def problem(self) -> tuple[str, str] | None:
        """(field, what is wrong), or None."""
        T = len(np.atleast_1d(self.frame_ids))
        return _first(
            _array_problem("frame_ids", self.frame_ids, (None,), "iu", "frame numbers"),
            _array_problem("global_orient", self.global_orient, (T, 3), "f", "finite axis-angles (rad)"),
            _array_problem("body_pose", self.body_pose, (T, NUM_JOINTS - 1, 3), "f", "finite axis-angles (rad)"),
            _array_problem("betas", self.betas, (NUM_BETAS,), "f", "finite shape coefficients"),
            _array_problem("transl", self.transl, (T, 3), "f", "finite translations (m)"),
            _array_problem("joints", self.joints, (T, NUM_JOINTS, 3), "f", "finite joints (m)"),
            _array_problem("keypoints", self.keypoints, (T, len(KEYPOINTS), 3), "f", "finite keypoints (m)"),
            _array_problem("feet", self.feet, (T, 4, 3), "f", "finite heels and toes (m)"),
            None if self.contact is None else _array_problem("contact", self.contact, (T, 4), "b", "booleans"),
            _extent_problem("joints", np.asarray(self.joints)),
        )

    def smpl(self) -> dict[str, np.ndarray]:
        """The parameters the body model poses (``BodyModel.pose``)."""
        return {key: getattr(self, key) for key in self.SMPL}


@dataclass(frozen=True)
class Keypoints2D(_Contract):
    """One view's detections per raw frame: ``keypoints`` (T, 23, 3: x, y in pixels of the upright stored
    image, confidence in [0, 1]; 0 where not found; capture4d.body.skeleton.KEYPOINTS), a person box
    ``boxes`` (T, 4: x0, y0, x1, y1 px; zeros where none), ``frame_ids``/``view_frame_ids`` (T,), the
    ``backend`` and a ``note`` on it; the person ``masks`` (T, H, W) where the detector segments.
    Written by keypoints_2d (``keypoints.npz``)."""

    keypoints: np.ndarray  # (T, 23, 3)
    boxes: np.ndarray  # (T, 4)
    frame_ids: np.ndarray
    view_frame_ids: np.ndarray
    backend: np.ndarray  # () str
    note: np.ndarray  # () str
    masks: np.ndarray | None = None

    KEYS = ("keypoints", "boxes", "frame_ids", "view_frame_ids", "backend", "note")
    OPTIONAL = ("masks",)

    def problem(self) -> tuple[str, str] | None:
        """(field, what is wrong), or None."""
        T = len(np.atleast_1d(self.frame_ids))
        problem = _first(
            _array_problem("frame_ids", self.frame_ids, (None,), "iu", "frame numbers"),
            _array_problem("view_frame_ids", self.view_frame_ids, (T,), "iu", "frame numbers"),
            _array_problem("keypoints", self.keypoints, (T, len(KEYPOINTS), 3), "f", "finite x, y (px), confidence"),
            _array_problem("boxes", self.boxes, (T, 4), "f", "finite person boxes (px)"),
            _array_problem("backend", self.backend, (), "U", "a name"),
            _array_problem("note", self.note, (), "U", "a text"),
            None if self.masks is None else _array_problem("masks", self.masks, (T, None, None), "b", "person masks"),
        )
        if problem:
            return problem
        confidence = np.asarray(self.keypoints)[..., 2]
        if not ((confidence >= 0) & (confidence <= 1)).all():
            return "keypoints", "confidences (the third value) must lie in [0, 1]"
        return None

    def synchronised(self, path: str | Path, sync: dict, view: str) -> np.ndarray:
        """The keypoints (T_sync, 23, 3) of the synchronised interval of ``sync`` (sync.json's ``start``
        and ``frames``): row i is synchronised frame i; ``path`` is named in the error."""
        start, count = int(sync["start"][view]), int(sync["frames"])
        if len(self.keypoints) < start + count:
            raise InputError(
                f"{path}, field 'keypoints': {len(self.keypoints)} frames of {view}, the synchronised "
                f"interval needs frames {start} to {start + count - 1}"
            )
        return self.keypoints[start : start + count]


@dataclass(frozen=True)
class Keypoints3D(_Contract):
    """Triangulated keypoints per synchronised frame (``frame_ids`` (T,)) in the scene's world (m):
    refined ``joints`` and the plain DLT's ``joints_dlt`` (T, 23, 3; NaN where none), ``valid``, ``status``
    (index into ``status_names``), the agreeing views' mean ``confidence`` (T, 23), ``residual_px`` (V, T, 23),
    which view-frames had left and right ``swapped`` (V, T), the repaired 2D ``keypoints2d`` (V, T, 23, 3)
    and the ``status_counts`` per status name. Written by triangulate (``keypoints3d.npz``)."""

    frame_ids: np.ndarray
    joints: np.ndarray
    valid: np.ndarray
    confidence: np.ndarray
    residual_px: np.ndarray
    swapped: np.ndarray
    joints_dlt: np.ndarray
    status: np.ndarray
    status_names: np.ndarray
    status_counts: np.ndarray
    keypoints2d: np.ndarray

    KEYS = (
        "frame_ids",
        "joints",
        "valid",
        "confidence",
        "residual_px",
        "swapped",
        "joints_dlt",
        "status",
        "status_names",
        "status_counts",
        "keypoints2d",
    )

    def problem(self) -> tuple[str, str] | None:
        """(field, what is wrong), or None."""
        T, J = len(np.atleast_1d(self.frame_ids)), len(KEYPOINTS)
        V, S = len(np.atleast_1d(self.keypoints2d)), len(np.atleast_1d(self.status_names))
        problem = _first(
            _array_problem("frame_ids", self.frame_ids, (None,), "iu", "frame numbers"),
            _array_problem("keypoints2d", self.keypoints2d, (None, T, J, 3), "f", "finite 2D keypoints (px)"),
            _array_problem("joints", self.joints, (T, J, 3), "f", "joints (m, NaN where none)", True),
            _array_problem("joints_dlt", self.joints_dlt, (T, J, 3), "f", "joints (m, NaN where none)", True),
            _array_problem("valid", self.valid, (T, J), "b", "booleans"),
            _array_problem("confidence", self.confidence, (T, J), "f", "finite confidences"),
            _array_problem("residual_px", self.residual_px, (V, T, J), "f", "residuals (px, NaN where none)", True),
            _array_problem("swapped", self.swapped, (V, T), "b", "booleans"),
            _array_problem("status_names", self.status_names, (None,), "U", "names"),
            _array_problem("status", self.status, (T, J), "iu", "status codes"),
            _array_problem("status_counts", self.status_counts, (S,), "iu", "counts"),
        )
        if not problem and not np.isfinite(np.asarray(self.joints)[np.asarray(self.valid)]).all():
            problem = "joints", "a valid joint is not finite"
        return problem or _extent_problem("joints", np.where(np.asarray(self.valid)[..., None], self.joints, np.nan))
