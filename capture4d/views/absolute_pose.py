"""Frames of a phone into the scene's sparse model, one at a time.

SIFT on the frame with the person left out (their mask, or else their box), matched
against the descriptors of the scene images' triangulated keypoints, and an absolute
pose by LO-RANSAC (pycolmap).
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pycolmap

from ..geometry import invert, pixel_corner_intrinsics, reprojection_px
from ..io import read_image, read_npz
from ..logs import Progress
from ..scene.colmap import extraction_options
from ..settings import RegisterViews


@dataclass
class SceneBank:
    """Descriptors of the scene's triangulated keypoints and their 3D points."""

    descriptors: np.ndarray  # (M, 128) float32, unit length
    xyz: np.ndarray  # (M, 3)
    matcher: cv2.FlannBasedMatcher


def _unit(descriptors: np.ndarray) -> np.ndarray:
    d = descriptors.astype(np.float32)
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-6)


def scene_bank(model: pycolmap.Reconstruction, database_path) -> SceneBank:
    # COLMAP opens databases read-write (and touches them); read a private copy so the
    # scene's database, an input of this stage, stays as it was.
    with tempfile.TemporaryDirectory() as work:
        copy = Path(work) / "database.db"
        shutil.copyfile(database_path, copy)
        return _scene_bank(model, copy)


def _scene_bank(model: pycolmap.Reconstruction, database_path: Path) -> SceneBank:
    db = pycolmap.Database.open(database_path)
    try:
        descriptors, xyz = [], []
        for image_id, image in model.images.items():
            ids = np.array([p.point3D_id if p.has_point3D() else -1 for p in image.points2D])
            keep = np.where(ids >= 0)[0]
            if not len(keep):
                continue
            desc = np.asarray(db.read_descriptors(image_id).data)
            descriptors.append(desc[keep])
            xyz.append(np.array([model.points3D[int(i)].xyz for i in ids[keep]]))
    finally:
        db.close()
    if not descriptors:
        raise ValueError("the scene's sparse model has no triangulated points to register against")
    descriptors = _unit(np.concatenate(descriptors))
    matcher = cv2.FlannBasedMatcher(dict(algorithm=1, trees=4), dict(checks=64))
    matcher.add([descriptors])
    matcher.train()
    return SceneBank(descriptors, np.concatenate(xyz), matcher)


def _features(gray: np.ndarray, extractor) -> tuple[np.ndarray, np.ndarray]:
    keypoints, descriptors = extractor.extract_from_uint8_array(gray)
    xy = np.array([(k.x, k.y) for k in keypoints], float).reshape(-1, 2)
    return xy, _unit(np.asarray(descriptors.data))


def person_region(
    shape: tuple[int, int], box: np.ndarray | None, mask: np.ndarray | None, pad_px: int = 15
) -> np.ndarray:
    """Pixels to keep scene features away from: the person's mask, or else its box, padded."""
    region = np.zeros(shape, bool)
    if mask is not None and mask.any():
        region = cv2.dilate(mask.astype(np.uint8), np.ones((2 * pad_px + 1, 2 * pad_px + 1), np.uint8)) > 0
    elif box is not None and np.any(box):
        x0, y0, x1, y1 = np.round(box).astype(int)
        region[max(y0 - pad_px, 0) : y1 + pad_px + 1, max(x0 - pad_px, 0) : x1 + pad_px + 1] = True
    return region


def register_frame(
    image: np.ndarray,
    person: np.ndarray,
    K: np.ndarray,
    bank: SceneBank,
    extractor,
    ratio: float,
    max_error_px: float,
    min_inliers: int,
) -> dict | None:
    """Absolute pose of one frame in the scene world, or None when it does not register.
    ``person`` (H, W) marks the pixels whose features are left out."""
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
    xy, descriptors = _features(np.ascontiguousarray(gray), extractor)
    col = np.clip(np.round(xy[:, 0]).astype(int), 0, gray.shape[1] - 1)
    row = np.clip(np.round(xy[:, 1]).astype(int), 0, gray.shape[0] - 1)
    outside = ~person[row, col]
    xy, descriptors = xy[outside], descriptors[outside]
    if len(xy) < min_inliers:
        return None
    pairs = bank.matcher.knnMatch(descriptors, k=2)
    query, train = [], []
    for pair in pairs:
        if len(pair) == 2 and pair[0].distance < ratio * pair[1].distance:
            query.append(pair[0].queryIdx)
            train.append(pair[0].trainIdx)
    if len(query) < min_inliers:
        return None
    height, width = gray.shape
    K = pixel_corner_intrinsics(K)  # COLMAP's pixel convention, as its SIFT keypoints use
    camera = pycolmap.Camera(model="PINHOLE", width=width, height=height, params=[K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
    options = pycolmap.AbsolutePoseEstimationOptions()
    options.ransac.max_error = max_error_px
    options.ransac.random_seed = 0
    result = pycolmap.estimate_and_refine_absolute_pose(xy[query], bank.xyz[train], camera, options)
    if result is None or result["num_inliers"] < min_inliers:
        return None
    inliers = np.asarray(result["inlier_mask"], bool)
    w2c = np.vstack([result["cam_from_world"].matrix(), [0, 0, 0, 1]])
    return {
        "c2w": invert(w2c),
        "inliers": int(result["num_inliers"]),
        "matches": len(query),
        "points2D": xy[query][inliers],
        "points3D": bank.xyz[train][inliers],
    }


def register_sampled(view_files, sampled, K, bank: SceneBank, settings: RegisterViews, threads: int, where):
    """:func:`register_frame` on each sampled frame (the person's mask or box left out): the
    registered ones' results by frame."""
    scene, sequence, name = where
    detections = read_npz(view_files["keypoints"], ("boxes",))
    boxes, masks = detections["boxes"], detections.get("masks")
    options = extraction_options(settings.max_features, threads, settings.first_octave)
    extractor = pycolmap.FeatureExtractor.create(options, pycolmap.Device.cpu)
    details: dict[int, dict] = {}
    progress = Progress(f"{scene}/{sequence} {name}: registering", len(sampled), unit="frames")
    for step, i in enumerate(sampled, 1):
        progress(step, registered=len(details))
        image = read_image(Path(view_files["frames"]) / f"{i:06d}.jpg", scene, sequence)
        person = person_region(image.shape[:2], boxes[i], None if masks is None else masks[i])
        result = register_frame(
            image, person, K, bank, extractor, settings.ratio, settings.max_error_px, settings.min_inliers
        )
        if result is not None:
            details[int(i)] = result
    return details


def registration_figures(details: dict, c2w: np.ndarray, K: np.ndarray, sampled: int) -> dict:
    """How many frames registered, their inliers, and the scene points' reprojection error at the
    registered poses and at the fitted trajectory's."""
    at_registered = [reprojection_px(d["points3D"], K, d["c2w"], d["points2D"]) for d in details.values()]
    at_trajectory = [reprojection_px(d["points3D"], K, c2w[i], d["points2D"]) for i, d in details.items()]
    return {
        "sampled": sampled,
        "registered": len(details),
        "registered_ratio": len(details) / sampled,
        "inliers_per_frame_median": float(np.median([d["inliers"] for d in details.values()])),
        "reprojection_px_registered_median": float(np.median(np.concatenate(at_registered))),
        "reprojection_px_trajectory_median": float(np.median(np.concatenate(at_trajectory))),
    }
