"""Phone cameras into the scene's world.

A sample of each view's frames is registered into the scene's sparse model: SIFT on
the frame with the person's box left out, matched against the descriptors of the
scene images' triangulated keypoints, and an absolute pose by LO-RANSAC (pycolmap).
The phone's own trajectory is then fitted to its registered frames: yaw and
translation (and scale when asked) in closed form inside RANSAC, since both worlds
are metric and gravity-aligned. A phone's visual-inertial odometry drifts, in heading
most (its gravity-free axis), a little in tilt, and in position, so one rigid transform
is not enough: a smooth, low-frequency correction of each camera's centre and of its
rotation (knots every second or so, linear in between) is fitted to the registered
frames by robust, smoothness-penalised least squares that leaves out a frame whose
registration disagrees with it, and the residuals are reported before and after.
"""

from __future__ import annotations

import itertools
import logging
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pycolmap
from scipy.spatial.transform import Rotation

from ..geometry import invert, pixel_corner_intrinsics, project, project_each, rot_z, rotation_angle_deg
from ..io import InputError, read_image, read_json, read_npz
from ..logs import Progress
from ..scene.colmap import extraction_options

log = logging.getLogger(__name__)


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


@dataclass(frozen=True)
class RegisterSettings:
    """The ``register`` settings of a view's registration (config.yaml)."""

    samples: int
    max_features: int
    first_octave: int
    ratio: float
    max_error_px: float
    min_inliers: int
    min_registered_ratio: float
    ransac_threshold_m: float
    with_scale: bool
    drift_knot_spacing_s: float
    drift_smoothness: float
    outlier_m: float
    outlier_deg: float


def register_view(
    scene_files: tuple[Path, Path],
    view_files: dict[str, Path],
    settings: RegisterSettings,
    threads: int,
    where: tuple[str, str, str],
) -> tuple[dict, dict]:
    """A view into the scene: frames sampled over the whole recording registered into the scene's
    sparse model, the phone trajectory fitted to them; the arrays of registration.npz and the report.

    ``scene_files`` are the sparse model's folder and its feature database; ``view_files`` the
    view's ``frames`` folder, ``view`` (view.json), ``trajectory`` and ``keypoints`` (npz);
    ``where`` is (scene, sequence, view), named in messages.
    """
    scene, sequence, name = where
    view = read_json(view_files["view"])
    K = np.asarray(view["K"])
    phone = read_npz(view_files["trajectory"], ("c2w",))["c2w"]
    bank = scene_bank(pycolmap.Reconstruction(str(scene_files[0])), scene_files[1])
    sampled = np.unique(np.linspace(0, len(phone) - 1, min(settings.samples, len(phone))).round().astype(int))
    details = _register_sampled(view_files, sampled, K, bank, settings, threads, where)
    log.info("%s/%s %s: %d of %d sampled frames registered", scene, sequence, name, len(details), len(sampled))
    if len(details) / len(sampled) < settings.min_registered_ratio or len(details) < 3:
        raise InputError(
            f"{scene}/{sequence} view {name}: only {len(details)} of {len(sampled)} sampled "
            f"frames registered into the scene's sparse model (need {settings.min_registered_ratio:.0%}); "
            "check that the scene scan covers what this phone filmed"
        )
    c2w, report, parameters = align_trajectory(
        phone,
        {i: d["c2w"] for i, d in details.items()},
        view["fps"],
        settings.ransac_threshold_m,
        settings.with_scale,
        settings.drift_knot_spacing_s,
        settings.drift_smoothness,
        np.random.default_rng(0),
        settings.outlier_m,
        settings.outlier_deg,
    )
    report.update(_registration_figures(details, c2w, K, len(sampled)))
    log.info("%s/%s %s registration: %s", scene, sequence, name, report)
    frames = sorted(details)
    fit = {
        "frame_ids": np.arange(len(phone)),
        "phone_c2w": phone,
        "c2w": c2w,
        "K": K,
        "fps": view["fps"],
        "registered_frames": np.array(frames),
        "point_frame": np.concatenate([np.full(len(details[f]["points2D"]), f) for f in frames]),
        "points2D": np.concatenate([details[f]["points2D"] for f in frames]),
        "points3D": np.concatenate([details[f]["points3D"] for f in frames]),
        **{f"fit_{k}": v for k, v in parameters.items()},
    }
    return fit, report


def _register_sampled(view_files, sampled, K, bank: SceneBank, settings: RegisterSettings, threads: int, where):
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


def _registration_figures(details: dict, c2w: np.ndarray, K: np.ndarray, sampled: int) -> dict:
    """How many frames registered, their inliers, and the scene points' reprojection error at the
    registered poses and at the fitted trajectory's."""
    at_registered = [reprojection_px(d["c2w"], K, d["points2D"], d["points3D"]) for d in details.values()]
    at_trajectory = [reprojection_px(c2w[i], K, d["points2D"], d["points3D"]) for i, d in details.items()]
    return {
        "sampled": sampled,
        "registered": len(details),
        "registered_ratio": len(details) / sampled,
        "inliers_per_frame_median": float(np.median([d["inliers"] for d in details.values()])),
        "reprojection_px_registered_median": float(np.median(np.concatenate(at_registered))),
        "reprojection_px_trajectory_median": float(np.median(np.concatenate(at_trajectory))),
    }


def fit_yaw_translation(
    source: np.ndarray,
    target: np.ndarray,
    source_rot: np.ndarray | None = None,
    target_rot: np.ndarray | None = None,
    with_scale: bool = False,
    rotation_weight_m2: float = 1.0,
) -> tuple[float, float, np.ndarray]:
    """(scale, yaw, translation) with target ~ s Rz(yaw) source + t, in closed form.

    Positions give the yaw from their horizontal spread; camera rotations, when given,
    add ``rotation_weight_m2`` times the agreement of Rz(yaw) R_source with R_target.
    """
    mu_s, mu_t = source.mean(0), target.mean(0)
    a, b = source - mu_s, target - mu_t
    cos = np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])
    sin = np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    if source_rot is not None and target_rot is not None:
        m = np.einsum("nij,nkj->ik", target_rot, source_rot)  # sum of R_target R_source^T
        cos += rotation_weight_m2 * (m[0, 0] + m[1, 1])
        sin += rotation_weight_m2 * (m[1, 0] - m[0, 1])
    yaw = float(np.arctan2(sin, cos))
    rz = rot_z(yaw)
    scale = float(np.sum(b * (a @ rz.T)) / np.sum(a * a)) if with_scale and np.sum(a * a) > 0 else 1.0
    return scale, yaw, mu_t - scale * rz @ mu_s


def ransac_yaw_translation(
    source: np.ndarray,
    target: np.ndarray,
    source_rot: np.ndarray,
    target_rot: np.ndarray,
    threshold_m: float,
    with_scale: bool,
    rng: np.random.Generator,
    trials: int = 200,
) -> tuple[float, float, np.ndarray, np.ndarray]:
    """RANSAC over registered frames (minimal sample: two frames); refit on the inliers."""
    n = len(source)
    best = np.zeros(n, bool)
    for _ in range(trials if n > 2 else 1):
        pick = rng.choice(n, size=min(2, n), replace=False)
        s, yaw, t = fit_yaw_translation(source[pick], target[pick], source_rot[pick], target_rot[pick], with_scale)
        residual = np.linalg.norm(s * source @ rot_z(yaw).T + t - target, axis=1)
        inliers = residual < threshold_m
        if inliers.sum() > best.sum():
            best = inliers
    if best.sum() < 2:
        best = np.ones(n, bool)
    s, yaw, t = fit_yaw_translation(source[best], target[best], source_rot[best], target_rot[best], with_scale)
    return s, yaw, t, best


def drift_correction(
    times: np.ndarray,
    residual: np.ndarray,
    all_times: np.ndarray,
    knot_spacing_s: float,
    smoothness: float,
    weights: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Knot times and smooth corrections at them (K, D) that best explain ``residual``
    (N, D) at ``times``, each residual weighted by ``weights``; :func:`offsets_at`
    evaluates them at any time.

    Corrections are linear between knots ``knot_spacing_s`` apart; a second-difference
    penalty (weight ``smoothness``) keeps them low-frequency, and a knot no registered
    frame constrains follows its neighbours.
    """
    t0, t1 = all_times.min(), all_times.max()
    n_knots = max(int(np.ceil((t1 - t0) / knot_spacing_s)) + 1, 2)
    knots = np.linspace(t0, t1, n_knots)
    a = _basis(knots, times)
    w = np.ones(len(times)) if weights is None else weights
    d2 = np.diff(np.eye(n_knots), n=2, axis=0) if n_knots > 2 else np.zeros((0, n_knots))
    system = a.T @ (w[:, None] * a) + smoothness * d2.T @ d2 + 1e-6 * np.eye(n_knots)
    return knots, np.linalg.solve(system, a.T @ (w[:, None] * residual))


def _basis(knots: np.ndarray, times: np.ndarray) -> np.ndarray:
    b = np.zeros((len(times), len(knots)))
    idx = np.clip(np.searchsorted(knots, times, side="right") - 1, 0, len(knots) - 2)
    frac = np.clip((times - knots[idx]) / (knots[idx + 1] - knots[idx]), 0.0, 1.0)
    b[np.arange(len(times)), idx] = 1 - frac
    b[np.arange(len(times)), idx + 1] = frac
    return b


def offsets_at(knots: np.ndarray, knot_values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The correction at ``times``: linear between knots, held beyond them."""
    return _basis(knots, times) @ knot_values


def _rotvec(rotations: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(rotations).as_rotvec()


def drifted_cameras(
    phone_c2w: np.ndarray,
    times: np.ndarray,
    scale: float,
    yaw: float,
    translation: np.ndarray,
    knots: np.ndarray,
    knot_offsets: np.ndarray,
    knot_rotations: np.ndarray,
    rotation_yaw: float | None = None,
) -> np.ndarray:
    """Scene-world cameras from the phone's poses and its drift model.

    The phone world maps to the scene by ``scale``, ``yaw`` and ``translation``; the
    odometry's drift is a smooth offset of the camera centre and a smooth small rotation
    of the camera about its own centre (rotation vectors, both linear between
    ``knots``). ``rotation_yaw`` (default ``yaw``) is the yaw applied to orientations,
    so a refinement can keep it fixed and leave constant heading to the rotation knots.
    """
    rz = rot_z(yaw)
    c2w = phone_c2w.copy()
    correction = Rotation.from_rotvec(offsets_at(knots, knot_rotations, times)).as_matrix()
    c2w[:, :3, :3] = correction @ rot_z(yaw if rotation_yaw is None else rotation_yaw) @ phone_c2w[:, :3, :3]
    c2w[:, :3, 3] = scale * phone_c2w[:, :3, 3] @ rz.T + translation + offsets_at(knots, knot_offsets, times)
    return c2w


def align_trajectory(
    phone_c2w: np.ndarray,
    registered: dict[int, np.ndarray],
    fps: float,
    threshold_m: float,
    with_scale: bool,
    knot_spacing_s: float,
    smoothness: float,
    rng: np.random.Generator,
    outlier_m: float = 0.05,
    outlier_deg: float = 1.0,
) -> tuple[np.ndarray, dict, dict]:
    """Scene-world camera-to-world for every frame of ``phone_c2w``, a report and the fit's parameters.

    ``registered`` maps rows of ``phone_c2w`` (frames ``1 / fps`` apart, whichever they
    are) to their poses in the scene. A rigid yaw and translation by RANSAC first; then
    the smooth drift (centre offset and rotation, :func:`drifted_cameras`) fitted to
    the registered frames by iteratively reweighted least squares (Cauchy weights at a
    third of the gates): a frame whose centre or rotation stays more than ``outlier_m``
    or ``outlier_deg`` from the smooth fit is a wrong registration and is left out.
    """
    frames = np.array(sorted(registered))
    reg = np.array([registered[f] for f in frames])
    src, dst = phone_c2w[frames, :3, 3], reg[:, :3, 3]
    scale, yaw, trans, inliers = ransac_yaw_translation(
        src, dst, phone_c2w[frames, :3, :3], reg[:, :3, :3], threshold_m, with_scale, rng
    )
    times = np.arange(len(phone_c2w)) / fps
    centre_res = dst - (scale * src @ rot_z(yaw).T + trans)
    rotation_res = _rotvec(reg[:, :3, :3] @ np.swapaxes(rot_z(yaw) @ phone_c2w[frames, :3, :3], 1, 2))
    before_c, before_r = np.linalg.norm(centre_res, axis=1), np.degrees(np.linalg.norm(rotation_res, axis=1))
    knots, knot_offsets, knot_rotations, keep = _robust_drift(
        times, frames, centre_res, rotation_res, inliers, knot_spacing_s, smoothness, outlier_m, outlier_deg
    )
    corrected = drifted_cameras(phone_c2w, times, scale, yaw, trans, knots, knot_offsets, knot_rotations)
    after_c = np.linalg.norm(corrected[frames, :3, 3] - dst, axis=1)
    after_r = rotation_angle_deg(corrected[frames, :3, :3], reg[:, :3, :3])
    parameters = {
        "scale": scale,
        "yaw": yaw,
        "translation": trans,
        "knots": knots,
        "knot_offsets": knot_offsets,
        "knot_rotations": knot_rotations,
        "inlier_frames": frames[keep],
    }
    report = _alignment_report(parameters, frames, inliers, keep, (before_c, before_r), (after_c, after_r), times)
    return corrected, report, parameters


def _alignment_report(fit: dict, frames, inliers, keep, before, after, times: np.ndarray) -> dict:
    """The alignment's figures: the rigid fit, the frames kept, the (centre, rotation) residuals of
    the kept frames ``before`` and ``after`` the drift correction, and the correction's size."""
    heading = np.degrees(offsets_at(fit["knots"], fit["knot_rotations"], times))

    def spread(values):
        return {"median": float(np.median(values[keep])), "max": float(values[keep].max())}

    offsets = offsets_at(fit["knots"], fit["knot_offsets"], times)
    return {
        "yaw_deg": float(np.degrees(fit["yaw"])),
        "scale": fit["scale"],
        "translation": fit["translation"],
        "ransac_inliers": int(inliers.sum()),
        "registered_frames": len(frames),
        "inliers": int(keep.sum()),
        "outlier_frames": frames[~keep].tolist(),
        "centre_residual_before_m": spread(before[0]),
        "centre_residual_after_m": spread(after[0]),
        "rotation_residual_before_deg": spread(before[1]),
        "rotation_residual_after_deg": spread(after[1]),
        "drift_correction_max_m": float(np.linalg.norm(offsets, axis=1).max()),
        "heading_correction_deg": [float(heading[:, 2].min()), float(heading[:, 2].max())],
        "tilt_correction_max_deg": float(np.linalg.norm(heading[:, :2], axis=1).max()),
    }


def _robust_drift(
    times: np.ndarray,
    frames: np.ndarray,
    centre_res: np.ndarray,
    rotation_res: np.ndarray,
    inliers: np.ndarray,
    knot_spacing_s: float,
    smoothness: float,
    outlier_m: float,
    outlier_deg: float,
):
    """The drift's knots, centre offsets and rotations fitted to the registered ``frames``' residuals
    by iteratively reweighted least squares, starting from the RANSAC ``inliers``; and the frames kept."""
    outlier_rad = np.radians(outlier_deg)
    keep, weights = inliers, inliers.astype(float)
    for iteration in range(10):
        knots, knot_offsets = drift_correction(times[frames], centre_res, times, knot_spacing_s, smoothness, weights)
        _, knot_rotations = drift_correction(times[frames], rotation_res, times, knot_spacing_s, smoothness, weights)
        error_c = np.linalg.norm(centre_res - offsets_at(knots, knot_offsets, times[frames]), axis=1)
        error_r = np.linalg.norm(rotation_res - offsets_at(knots, knot_rotations, times[frames]), axis=1)
        previous, keep = keep, (error_c < outlier_m) & (error_r < outlier_rad)
        if keep.sum() < 2:
            raise ValueError(f"only {keep.sum()} of {len(frames)} registered frames agree with a smooth trajectory")
        weights = keep / (1 + (3 * error_c / outlier_m) ** 2) / (1 + (3 * error_r / outlier_rad) ** 2)
        if np.array_equal(keep, previous) and iteration > 2:
            break
    return knots, knot_offsets, knot_rotations, keep


def reprojection_px(c2w: np.ndarray, K: np.ndarray, points2D: np.ndarray, points3D: np.ndarray) -> np.ndarray:
    return np.linalg.norm(project(points3D, K, c2w)[0] - points2D, axis=1)


@dataclass
class ViewFit:
    """One phone's trajectory fit: what the joint refinement starts from."""

    phone_c2w: np.ndarray  # (T, 4, 4) the phone's own poses per synchronised frame
    details: dict[int, dict]  # registered frame -> {"points2D", "points3D"} (RANSAC inliers)
    K: np.ndarray
    parameters: dict  # from align_trajectory


def _view_cameras(fit: ViewFit, params: np.ndarray, times: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """A view's cameras (at trajectory ``rows``, default all) from its refined parameters: the
    orientations keep the fitted yaw and leave any change of heading to the rotation knots,
    so the two never trade off."""
    rows = np.arange(len(fit.phone_c2w)) if rows is None else rows
    n_knots = len(fit.parameters["knots"])
    offsets, rotations = params[4 : 4 + 3 * n_knots].reshape(-1, 3), params[4 + 3 * n_knots :].reshape(-1, 3)
    return drifted_cameras(
        fit.phone_c2w[rows],
        times[rows],
        fit.parameters["scale"],
        params[0],
        params[1:4],
        fit.parameters["knots"],
        offsets,
        rotations,
        rotation_yaw=fit.parameters["yaw"],
    )


def _scene_matches(fits: list[ViewFit], points_per_frame: int):
    """Per view: its inlier registered frames, and (at most ``points_per_frame`` per frame, spread
    over the frame's matches) each scene point's frame row, 2D and 3D position."""
    frames, point_row, pts2d, pts3d = [], [], [], []
    for fit in fits:
        inliers = set(fit.parameters["inlier_frames"].tolist())
        kept = [f for f in sorted(fit.details) if f in inliers]
        picks = [
            np.unique(np.linspace(0, len(fit.details[f]["points2D"]) - 1, points_per_frame).astype(int)) for f in kept
        ]
        frames.append(np.array(kept, dtype=int))
        point_row.append(np.concatenate([np.full(len(p), i) for i, p in enumerate(picks)] or [np.zeros(0, int)]))
        pts2d.append(np.concatenate([fit.details[f]["points2D"][p] for f, p in zip(kept, picks)] or [np.zeros((0, 2))]))
        pts3d.append(np.concatenate([fit.details[f]["points3D"][p] for f, p in zip(kept, picks)] or [np.zeros((0, 3))]))
    return frames, point_row, pts2d, pts3d


class _JointRefinement:
    """The least-squares problem of refine_cameras: all views' parameters in one vector (per view:
    yaw, translation, knot offsets, knot rotations), its residuals and their sparsity."""

    def __init__(
        self,
        fits: list[ViewFit],
        fps: float,
        smoothness: float,
        keypoints: np.ndarray | None,
        human_weight: float,
        min_conf: float,
        every: int,
        keypoint_rows: list[np.ndarray] | None,
        points_per_frame: int,
    ):
        self.fits, self.smoothness, self.human_weight, self.keypoints = fits, smoothness, human_weight, keypoints
        self.times = [np.arange(len(fit.phone_c2w)) / fps for fit in fits]
        self.frames, self.point_row, self.pts2d, self.pts3d = _scene_matches(fits, points_per_frame)
        self.n_knots = [len(fit.parameters["knots"]) for fit in fits]
        self.splits = np.cumsum([4 + 6 * k for k in self.n_knots])[:-1]
        self.first = np.concatenate([[0], self.splits])
        self.human = False
        if keypoints is not None:
            self.human_frames = np.arange(0, keypoints.shape[1], every)
            self.rows = [
                self.human_frames if keypoint_rows is None else np.asarray(keypoint_rows[v])[self.human_frames]
                for v in range(len(fits))
            ]
            conf = keypoints[:, self.human_frames][..., 2]
            self.weights = np.where(conf >= min_conf, conf, 0.0)
            self.both = (self.weights > 0).all(0)
            self.human = bool(self.both.any())

    def start(self) -> np.ndarray:
        return np.concatenate(
            [
                np.concatenate(
                    [
                        [f.parameters["yaw"]],
                        f.parameters["translation"],
                        f.parameters["knot_offsets"].ravel(),
                        f.parameters["knot_rotations"].ravel(),
                    ]
                )
                for f in self.fits
            ]
        )

    def cameras(self, params):
        """Each view's cameras at its registered frames and, with the human term, at the keypoints' frames."""
        out = []
        for v, (fit, x) in enumerate(zip(self.fits, np.split(params, self.splits))):
            at = np.concatenate([self.frames[v], self.rows[v]]) if self.human else self.frames[v]
            c2w = _view_cameras(fit, x, self.times[v], at)
            out.append((c2w[: len(self.frames[v])], c2w[len(self.frames[v]) :]))
        return out

    def scene_errors(self, cams):
        return [
            project_each(cams[v][0][self.point_row[v]], fit.K, self.pts3d[v]) - self.pts2d[v]
            for v, fit in enumerate(self.fits)
        ]

    def human_errors(self, cams):
        from ..geometry import dlt, project_points, projection_matrices

        assert self.keypoints is not None
        observed = self.keypoints[:, self.human_frames, :, :2]
        P = np.stack([projection_matrices(fit.K, cams[v][1]) for v, fit in enumerate(self.fits)])
        points = dlt(P, observed, self.weights)
        errors = [
            np.linalg.norm(project_points(P[v], np.nan_to_num(points)) - observed[v], axis=-1)
            for v in range(len(self.fits))
        ]
        return np.stack(errors)[:, self.both]

    def residuals(self, params):
        cams = self.cameras(params)
        out = []
        for v, (x, scene) in enumerate(zip(np.split(params, self.splits), self.scene_errors(cams))):
            out.append(scene.ravel())
            if self.n_knots[v] > 2:  # smoothness in mm and mrad of second difference
                out.append(np.diff(x[4:].reshape(2, -1, 3), n=2, axis=1).ravel() * np.sqrt(self.smoothness) * 1000)
        if self.human:
            out.append(self.human_weight * self.human_errors(cams).ravel())
        return np.concatenate(out)

    def _columns(self, v, t):
        """(len(t), 16): the parameters view ``v``'s camera at each time depends on: yaw,
        translation and the two knots around it (offset and rotation)."""
        k = self.n_knots[v]
        j = np.clip(np.searchsorted(self.fits[v].parameters["knots"], t, side="right") - 1, 0, k - 2)
        knot = np.concatenate(
            [4 + block * 3 * k + 3 * (j[:, None] + i) + np.arange(3) for block in (0, 1) for i in (0, 1)], 1
        )
        return self.first[v] + np.concatenate([np.broadcast_to(np.arange(4), (len(t), 4)), knot], 1)

    def sparsity(self, n_params: int):
        """Which residual depends on which parameter, in the order residuals() writes them, so
        the finite-difference Jacobian needs a few evaluations rather than one per parameter."""
        from scipy.sparse import coo_matrix

        blocks = []  # (columns per residual row)
        for v in range(len(self.fits)):
            blocks.append(np.repeat(self._columns(v, self.times[v][self.frames[v]])[self.point_row[v]], 2, axis=0))
            k = self.n_knots[v]
            if k > 2:
                i = np.arange(k - 2)[None, :, None, None] + np.arange(3)[None, None, None, :]
                smooth_cols = (
                    self.first[v]
                    + 4
                    + 3 * k * np.arange(2)[:, None, None, None]
                    + 3 * i
                    + np.arange(3)[None, None, :, None]
                )
                blocks.append(np.pad(smooth_cols.reshape(-1, 3), ((0, 0), (0, 13)), mode="edge"))
        if self.human:
            at_frame = np.concatenate([self._columns(u, self.times[u][self.rows[u]]) for u in range(len(self.fits))], 1)
            blocks.append(np.tile(at_frame[np.nonzero(self.both)[0]], (len(self.fits), 1)))
        width = max(c.shape[1] for c in blocks)
        cols = np.concatenate([np.pad(b, ((0, 0), (0, width - b.shape[1])), mode="edge") for b in blocks])
        sparsity = coo_matrix(
            (np.ones(cols.size), (np.repeat(np.arange(len(cols)), cols.shape[1]), cols.ravel())),
            shape=(len(cols), n_params),
        ).tocsr()
        sparsity.data[:] = 1  # repeated columns (padding) summed above
        return sparsity

    def report(self, params, tag):
        cams = self.cameras(params)
        errors = np.concatenate([np.linalg.norm(e, axis=1) for e in self.scene_errors(cams)])
        out = {f"scene_reprojection_px_{tag}": float(np.median(errors))}
        if self.human:
            out[f"human_two_view_px_{tag}"] = float(np.median(self.human_errors(cams)))
        return out

    def heading_corrections_deg(self, per_view: list[np.ndarray]) -> list[list[float]]:
        """Each view's drift correction of the heading over its trajectory: [lowest, highest] in degrees."""
        headings = (
            offsets_at(f.parameters["knots"], x[4 + 3 * k :].reshape(-1, 3), t)[:, 2]
            for f, x, k, t in zip(self.fits, per_view, self.n_knots, self.times)
        )
        return [[float(np.degrees(h.min())), float(np.degrees(h.max()))] for h in headings]


# refine_cameras stops once a step gains less than this share of its cost: scipy's default
# (1e-8) ran the demo to its 50-step cap, 10 s more, no camera moving 0.02 mm after step 7.
REFINE_TOLERANCE = 1e-6


def refine_cameras(
    fits: list[ViewFit],
    fps: float,
    smoothness: float,
    keypoints: np.ndarray | None = None,
    human_weight: float = 0.1,
    min_conf: float = 0.6,
    every: int = 5,
    robust_px: float = 2.0,
    keypoint_rows: list[np.ndarray] | None = None,
    points_per_frame: int = 150,
) -> tuple[list[np.ndarray], dict]:
    """Refine every view's yaw, translation and drift (centre offset and rotation knots) together on

    - the reprojection of the scene points matched in each registered frame (at most
      ``points_per_frame`` of them, spread over the frame's matches), and
    - when ``keypoints`` (V, T, J, 3) are given, the two-view consistency of the human:
      joints both views see (confidence >= ``min_conf``, every ``every``-th frame) are
      triangulated with the current cameras and their reprojection error counts, scaled
      by ``human_weight`` (detections are noisier than SIFT points); keypoint frame ``i``
      is row ``keypoint_rows[v][i]`` of view ``v``'s trajectory (default: row ``i``),

    robustly (soft L1, pixels), with the drift kept smooth, until a step gains less than
    REFINE_TOLERANCE of the cost. Returns the cameras per view (one per row of its
    ``phone_c2w``) and a report of the residuals before and after.
    """
    from scipy.optimize import least_squares

    problem = _JointRefinement(
        fits, fps, smoothness, keypoints, human_weight, min_conf, every, keypoint_rows, points_per_frame
    )
    start = problem.start()
    summary = problem.report(start, "before")
    progress, evaluations = Progress("refine_cameras: least squares", unit="residual evaluations"), itertools.count(1)

    def residuals(params):
        stacked = problem.residuals(params)
        progress(next(evaluations), squared_px=float(stacked @ stacked))
        return stacked

    result = least_squares(
        residuals,
        start,
        loss="soft_l1",
        f_scale=robust_px,
        x_scale="jac",
        max_nfev=50,
        ftol=REFINE_TOLERANCE,
        jac_sparsity=problem.sparsity(len(start)),
    )
    log.info("refine_cameras: %d steps, %d Jacobians: %s", result.nfev, result.njev, result.message)
    summary.update(problem.report(result.x, "after"))
    per_view = np.split(result.x, problem.splits)
    summary["yaw_deg"] = [float(np.degrees(x[0])) for x in per_view]
    summary["heading_correction_deg"] = problem.heading_corrections_deg(per_view)
    return [_view_cameras(fit, x, t) for fit, x, t in zip(fits, per_view, problem.times)], summary
