"""The scene's sparse model with COLMAP (through pycolmap, SIFT on the CPU).

Features are matched between scan images, then triangulated with the scan's known
poses held fixed (COLMAP's point triangulator, whose bundle adjustment refines the
points only). The model therefore lives in the scan's metric, Z-up world, and later
stages register phone frames into it.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pycolmap

from ..geometry import invert, pixel_corner_intrinsics
from .frames import Scan

log = logging.getLogger(__name__)


def _extraction_options(max_features: int, threads: int) -> pycolmap.FeatureExtractionOptions:
    options = pycolmap.FeatureExtractionOptions()
    options.sift.max_num_features = max_features
    options.num_threads = threads
    options.use_gpu = False
    return options


def extract_and_match(
    scan: Scan, database: Path, matcher: str, max_features: int, sequential_overlap: int, threads: int
) -> None:
    """SIFT features for every scan image with its known pinhole intrinsics, then matching."""
    if database.exists():
        database.unlink()
    names = [frame.image for frame in scan.frames]
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = "PINHOLE"
    pycolmap.extract_features(
        database,
        scan.root,
        image_names=names,
        camera_mode=pycolmap.CameraMode.PER_IMAGE,
        reader_options=reader,
        extraction_options=_extraction_options(max_features, threads),
        device=pycolmap.Device.cpu,
    )
    by_name = {frame.image: frame for frame in scan.frames}
    db = pycolmap.Database.open(database)
    try:
        for image in db.read_all_images():
            camera = db.read_camera(image.camera_id)
            K = pixel_corner_intrinsics(by_name[image.name].K)
            camera.params = [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
            camera.has_prior_focal_length = True
            db.update_camera(camera)
    finally:
        db.close()
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = threads
    matching.use_gpu = False
    if matcher == "exhaustive":
        pycolmap.match_exhaustive(database, matching_options=matching, device=pycolmap.Device.cpu)
    elif matcher == "sequential":
        pairing = pycolmap.SequentialPairingOptions()
        pairing.overlap = sequential_overlap
        pycolmap.match_sequential(
            database, matching_options=matching, pairing_options=pairing, device=pycolmap.Device.cpu
        )
    else:
        raise ValueError(f"unknown matcher {matcher!r} (exhaustive or sequential)")


def triangulate_known_poses(scan: Scan, database: Path, work_dir: Path, threads: int) -> pycolmap.Reconstruction:
    """Triangulate the matches with every scan pose fixed; return the sparse model."""
    by_name = {frame.image: frame for frame in scan.frames}
    reconstruction = pycolmap.Reconstruction()
    db = pycolmap.Database.open(database)
    try:
        for image in db.read_all_images():
            reconstruction.add_camera_with_trivial_rig(db.read_camera(image.camera_id))
            keypoints = db.read_keypoints(image.image_id)[:, :2].astype(np.float64)
            posed = pycolmap.Image(
                name=image.name, keypoints=keypoints, camera_id=image.camera_id, image_id=image.image_id
            )
            w2c = invert(by_name[image.name].c2w)
            reconstruction.add_image_with_trivial_frame(posed, pycolmap.Rigid3d(w2c[:3, :4]))
    finally:
        db.close()
    options = pycolmap.IncrementalPipelineOptions()
    options.num_threads = threads
    options.ba_refine_focal_length = False
    options.ba_refine_principal_point = False
    options.ba_refine_extra_params = False
    work_dir.mkdir(parents=True, exist_ok=True)
    model = pycolmap.triangulate_points(reconstruction, database, scan.root, work_dir, options=options)
    _check_poses_fixed(model, by_name)
    return model


def _check_poses_fixed(model: pycolmap.Reconstruction, by_name) -> None:
    for image in model.images.values():
        w2c = invert(by_name[image.name].c2w)[:3, :4]
        drift = np.abs(image.cam_from_world().matrix() - w2c).max()
        if drift > 1e-6:
            raise RuntimeError(f"COLMAP moved the known pose of {image.name} by {drift:.2e}")


def model_statistics(model: pycolmap.Reconstruction, min_points: int = 20) -> dict:
    """Points, mean reprojection error, and images that observe at least ``min_points`` points."""
    observed = [image.num_points3D for image in model.images.values()]
    return {
        "colmap_points": model.num_points3D(),
        "colmap_mean_reproj_px": float(model.compute_mean_reprojection_error()),
        "colmap_mean_track_length": float(model.compute_mean_track_length()) if model.num_points3D() else 0.0,
        "colmap_images": model.num_images(),
        "colmap_registered": int(sum(n >= min_points for n in observed)),
    }


def reconstruct_incremental(
    image_dir: Path,
    work_dir: Path,
    threads: int,
    max_features: int = 8192,
    camera_params: str = "",
    mask_dir: Path | None = None,
    sequential_overlap: int = 0,
    init_min_tri_angle: float | None = None,
) -> pycolmap.Reconstruction:
    """Plain structure-from-motion (unknown poses) of an image folder: the largest model.
    ``mask_dir``: COLMAP masks (``<image name>.png``, features where a mask is black are dropped);
    ``sequential_overlap``: match each image with that many next ones (in name order), not all;
    ``init_min_tri_angle``: the initial pair's triangulation angle (degrees, COLMAP's default 16)."""
    database = work_dir / "database.db"
    if database.exists():
        database.unlink()
    work_dir.mkdir(parents=True, exist_ok=True)
    reader = pycolmap.ImageReaderOptions()
    if camera_params:
        reader.camera_model = "PINHOLE"
        reader.camera_params = camera_params
    if mask_dir is not None:
        reader.mask_path = str(mask_dir)
    pycolmap.extract_features(
        database,
        image_dir,
        camera_mode=pycolmap.CameraMode.SINGLE,
        reader_options=reader,
        extraction_options=_extraction_options(max_features, threads),
        device=pycolmap.Device.cpu,
    )
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = threads
    matching.use_gpu = False
    if sequential_overlap:
        pairing = pycolmap.SequentialPairingOptions()
        pairing.overlap = sequential_overlap
        pycolmap.match_sequential(
            database, matching_options=matching, pairing_options=pairing, device=pycolmap.Device.cpu
        )
    else:
        pycolmap.match_exhaustive(database, matching_options=matching, device=pycolmap.Device.cpu)
    options = pycolmap.IncrementalPipelineOptions()
    options.num_threads = threads
    if init_min_tri_angle is not None:
        options.mapper.init_min_tri_angle = init_min_tri_angle
    if camera_params:
        options.ba_refine_focal_length = False
        options.ba_refine_principal_point = False
    models = pycolmap.incremental_mapping(database, image_dir, work_dir, options=options)
    if not models:
        raise RuntimeError(f"{image_dir}: COLMAP could not reconstruct the images")
    return max(models.values(), key=lambda m: m.num_reg_images())
