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
from ..io import read_depth
from .frames import Scan

log = logging.getLogger(__name__)


def extraction_options(max_features: int, threads: int, first_octave: int) -> pycolmap.FeatureExtractionOptions:
    """COLMAP's SIFT on the CPU; ``first_octave`` -1 (COLMAP's default) finds features on the
    image doubled in size, 0 on the image as it is (about 4x faster, fewer small features)."""
    options = pycolmap.FeatureExtractionOptions()
    options.sift.max_num_features = max_features
    options.sift.first_octave = first_octave
    options.num_threads = threads
    options.use_gpu = False
    return options


def extract_and_match(
    scan: Scan,
    database: Path,
    matcher: str,
    max_features: int,
    sequential_overlap: int,
    threads: int,
    min_overlap: float,
    scene: str | None,
    first_octave: int,
) -> None:
    """SIFT features for every scan image with its known pinhole intrinsics, then matching:
    every pair (exhaustive), each image with the next ``sequential_overlap`` (sequential), or
    the pairs whose depth shows them a common surface (covisible, :func:`covisible_pairs`)."""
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
        extraction_options=extraction_options(max_features, threads, first_octave),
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
    _match(scan, database, matcher, sequential_overlap, threads, min_overlap, scene)


def _match(
    scan: Scan,
    database: Path,
    matcher: str,
    sequential_overlap: int,
    threads: int,
    min_overlap: float,
    scene: str | None,
) -> None:
    """Match the scan's images in ``database`` by ``matcher`` (see :func:`extract_and_match`)."""
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = threads
    matching.use_gpu = False
    if matcher == "exhaustive":
        # COLMAP logs each block of pairs it matches: blocks of 10 images show the progress of a
        # long matching (one block of 50, its default, kept the demo's log silent for a minute).
        pairing = pycolmap.ExhaustivePairingOptions(block_size=10)
        pycolmap.match_exhaustive(
            database, matching_options=matching, pairing_options=pairing, device=pycolmap.Device.cpu
        )
    elif matcher == "sequential":
        pairing = pycolmap.SequentialPairingOptions()
        pairing.overlap = sequential_overlap
        pycolmap.match_sequential(
            database, matching_options=matching, pairing_options=pairing, device=pycolmap.Device.cpu
        )
    elif matcher == "covisible":
        pairs = database.parent / "pairs.txt"
        pairs.write_text("".join(f"{a} {b}\n" for a, b in covisible_pairs(scan, min_overlap, scene)))
        pycolmap.match_image_pairs(
            database,
            matching_options=matching,
            pairing_options=pycolmap.ImportedPairingOptions(match_list_path=str(pairs)),
            device=pycolmap.Device.cpu,
        )
    else:
        raise ValueError(f"unknown matcher {matcher!r} (exhaustive, sequential or covisible)")


def covisible_pairs(scan: Scan, min_overlap: float, scene: str | None = None, step_px: int = 16) -> list:
    """Image name pairs whose known poses and depth show them a common surface: of each one's
    depth pixels (a grid every ``step_px``), at least ``min_overlap`` land inside the other's
    image with a depth that agrees (not hidden). Every other pair sees nothing in common, so
    matching it can only add wrong matches; a frame without depth is paired with every frame."""
    views = [_depth_view(scan, frame, scene, step_px) for frame in scan.frames]
    n = len(views)
    overlap = np.ones((n, n))
    for i, j in ((i, j) for i in range(n) for j in range(n) if i != j):
        if views[i] is not None and views[j] is not None:
            overlap[i, j] = _seen_share(views[i][0], *views[j][1:])
    pick = np.minimum(overlap, overlap.T) >= min_overlap
    names = [frame.image for frame in scan.frames]
    return [(names[i], names[j]) for i in range(n) for j in range(i + 1, n) if pick[i, j]]


def _depth_view(scan: Scan, frame, scene: str | None, step_px: int):
    """A frame's world points on a pixel grid (where its depth is valid), its depth map, the
    intrinsics of the depth map and its world-to-camera; None without depth."""
    if frame.depth is None:
        return None
    depth = read_depth(scan.root / frame.depth, scan.depth_scale, scene)
    h, w = depth.shape
    K = frame.K * np.array([[w / frame.width], [h / frame.height], [1.0]])  # depth at its own resolution
    ys, xs = np.mgrid[step_px // 2 : h : step_px, step_px // 2 : w : step_px]
    z = depth[ys, xs]
    ok = z > 0
    rays = np.stack([(xs[ok] - K[0, 2]) / K[0, 0], (ys[ok] - K[1, 2]) / K[1, 1], np.ones(ok.sum())], 1)
    points = (rays * z[ok, None]) @ frame.c2w[:3, :3].T + frame.c2w[:3, 3]
    return points, depth, K, invert(frame.c2w)


def _seen_share(points: np.ndarray, depth: np.ndarray, K: np.ndarray, w2c: np.ndarray) -> float:
    """The share of world ``points`` that a camera (depth map, intrinsics, world-to-camera) sees
    unhidden: in its image, in front, within 5 cm + 2 % of its depth there."""
    if not len(points):
        return 0.0
    cam = points @ w2c[:3, :3].T + w2c[:3, 3]
    z = cam[:, 2]
    front = z > 0.05
    u = np.round(K[0, 0] * cam[front, 0] / z[front] + K[0, 2]).astype(int)
    v = np.round(K[1, 1] * cam[front, 1] / z[front] + K[1, 2]).astype(int)
    h, w = depth.shape
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    zf = z[front][inside]
    return float((np.abs(depth[v[inside], u[inside]] - zf) < 0.05 + 0.02 * zf).sum() / len(points))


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
        extraction_options=extraction_options(max_features, threads, first_octave=-1),  # COLMAP's own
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
