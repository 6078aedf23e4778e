"""Phone cameras into the scene's world.

A sample of each view's frames is registered into the scene's sparse model: SIFT on
the frame with the person's box left out, matched against the descriptors of the
scene images' triangulated keypoints, and an absolute pose by LO-RANSAC (pycolmap).
The phone's own trajectory is then fitted to its registered frames: yaw and
translation (and scale when asked) in closed form inside RANSAC, since both worlds
are metric and gravity-aligned. A phone's SLAM drifts, so one rigid transform is not
enough: a smooth, low-frequency translation correction (knots every few seconds,
linear in between) is fitted to the registered frames by least squares with a
smoothness penalty, and the residual is reported before and after.
"""
from __future__ import annotations

import logging
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pycolmap

from ..geometry import invert, project, rigid, rot_z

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


def make_extractor(max_features: int, threads: int):
    options = pycolmap.FeatureExtractionOptions()
    options.sift.max_num_features = max_features
    options.num_threads = threads
    options.use_gpu = False
    return pycolmap.FeatureExtractor.create(options, pycolmap.Device.cpu)


def register_frame(image: np.ndarray, box: np.ndarray | None, K: np.ndarray, bank: SceneBank, extractor,
                   ratio: float, max_error_px: float, min_inliers: int) -> dict | None:
    """Absolute pose of one frame in the scene world, or None when it does not register."""
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
    xy, descriptors = _features(np.ascontiguousarray(gray), extractor)
    if box is not None and np.any(box):
        x0, y0, x1, y1 = box
        pad_x, pad_y = 0.1 * (x1 - x0), 0.1 * (y1 - y0)
        outside = ~((xy[:, 0] > x0 - pad_x) & (xy[:, 0] < x1 + pad_x) & (xy[:, 1] > y0 - pad_y) & (xy[:, 1] < y1 + pad_y))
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
    camera = pycolmap.Camera(model="PINHOLE", width=width, height=height,
                             params=[K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
    options = pycolmap.AbsolutePoseEstimationOptions()
    options.ransac.max_error = max_error_px
    options.ransac.random_seed = 0
    result = pycolmap.estimate_and_refine_absolute_pose(xy[query], bank.xyz[train], camera, options)
    if result is None or result["num_inliers"] < min_inliers:
        return None
    inliers = np.asarray(result["inlier_mask"], bool)
    w2c = np.vstack([result["cam_from_world"].matrix(), [0, 0, 0, 1]])
    return {"c2w": invert(w2c), "inliers": int(result["num_inliers"]), "matches": len(query),
            "points2D": xy[query][inliers], "points3D": bank.xyz[train][inliers]}


def fit_yaw_translation(source: np.ndarray, target: np.ndarray, source_rot: np.ndarray | None = None,
                        target_rot: np.ndarray | None = None, with_scale: bool = False,
                        rotation_weight_m2: float = 1.0) -> tuple[float, float, np.ndarray]:
    """(scale, yaw, translation) with target ~ s Rz(yaw) source + t, in closed form.

    Positions give the yaw from their horizontal spread; camera rotations, when given,
    add ``rotation_weight_m2`` times the agreement of Rz(yaw) R_source with R_target.
    """
    mu_s, mu_t = source.mean(0), target.mean(0)
    a, b = source - mu_s, target - mu_t
    cos = np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])
    sin = np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    if source_rot is not None:
        m = np.einsum("nij,nkj->ik", target_rot, source_rot)  # sum of R_target R_source^T
        cos += rotation_weight_m2 * (m[0, 0] + m[1, 1])
        sin += rotation_weight_m2 * (m[1, 0] - m[0, 1])
    yaw = float(np.arctan2(sin, cos))
    rz = rot_z(yaw)
    scale = float(np.sum(b * (a @ rz.T)) / np.sum(a * a)) if with_scale and np.sum(a * a) > 0 else 1.0
    return scale, yaw, mu_t - scale * rz @ mu_s


def ransac_yaw_translation(source: np.ndarray, target: np.ndarray, source_rot: np.ndarray,
                           target_rot: np.ndarray, threshold_m: float, with_scale: bool,
                           rng: np.random.Generator, trials: int = 200) -> tuple[float, float, np.ndarray, np.ndarray]:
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


def drift_correction(times: np.ndarray, residual: np.ndarray, all_times: np.ndarray, knot_spacing_s: float,
                     smoothness: float) -> tuple[np.ndarray, np.ndarray]:
    """Knot times and smooth translation offsets at them (K, 3) that best explain
    ``residual`` at ``times``; :func:`offsets_at` evaluates them at any time.

    Offsets are linear between knots ``knot_spacing_s`` apart; a second-difference
    penalty (weight ``smoothness``) keeps the correction low-frequency, and a knot no
    registered frame constrains follows its neighbours.
    """
    t0, t1 = all_times.min(), all_times.max()
    n_knots = max(int(np.ceil((t1 - t0) / knot_spacing_s)) + 1, 2)
    knots = np.linspace(t0, t1, n_knots)

    def basis(t):
        b = np.zeros((len(t), n_knots))
        idx = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, n_knots - 2)
        frac = (t - knots[idx]) / (knots[idx + 1] - knots[idx])
        b[np.arange(len(t)), idx] = 1 - frac
        b[np.arange(len(t)), idx + 1] = frac
        return b

    a = basis(times)
    d2 = np.diff(np.eye(n_knots), n=2, axis=0) if n_knots > 2 else np.zeros((0, n_knots))
    system = a.T @ a + smoothness * d2.T @ d2 + 1e-6 * np.eye(n_knots)
    return knots, np.linalg.solve(system, a.T @ residual)


def offsets_at(knots: np.ndarray, knot_offsets: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The drift correction at ``times``: linear between knots."""
    return np.stack([np.interp(times, knots, knot_offsets[:, k]) for k in range(3)], 1)


def align_trajectory(phone_c2w: np.ndarray, registered: dict[int, np.ndarray], fps: float, threshold_m: float,
                     with_scale: bool, knot_spacing_s: float, smoothness: float,
                     rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """Scene-world camera-to-world for every frame of ``phone_c2w``, and a report."""
    frames = np.array(sorted(registered))
    reg = np.array([registered[f] for f in frames])
    src, dst = phone_c2w[frames, :3, 3], reg[:, :3, 3]
    scale, yaw, trans, inliers = ransac_yaw_translation(src, dst, phone_c2w[frames, :3, :3], reg[:, :3, :3],
                                                        threshold_m, with_scale, rng)
    transform = rigid(scale * rot_z(yaw), trans)
    aligned = transform @ phone_c2w
    aligned[:, :3, :3] /= scale  # keep rotations orthonormal; scale acts on positions only
    before = np.linalg.norm(aligned[frames, :3, 3] - dst, axis=1)
    times = np.arange(len(phone_c2w)) / fps
    knots, knot_offsets = drift_correction(times[frames[inliers]], (dst - aligned[frames, :3, 3])[inliers], times,
                                           knot_spacing_s, smoothness)
    offsets = offsets_at(knots, knot_offsets, times)
    corrected = aligned.copy()
    corrected[:, :3, 3] += offsets
    after = np.linalg.norm(corrected[frames, :3, 3] - dst, axis=1)
    report = {"yaw_deg": float(np.degrees(yaw)), "scale": scale, "translation": trans,
              "ransac_inliers": int(inliers.sum()), "registered_frames": len(frames),
              "centre_residual_before_m": {"median": float(np.median(before[inliers])), "max": float(before[inliers].max())},
              "centre_residual_after_m": {"median": float(np.median(after[inliers])), "max": float(after[inliers].max())},
              "drift_correction_max_m": float(np.linalg.norm(offsets, axis=1).max())}
    parameters = {"scale": scale, "yaw": yaw, "translation": trans, "knots": knots, "knot_offsets": knot_offsets,
                  "inlier_frames": frames[inliers]}
    return corrected, report, parameters


def reprojection_px(c2w: np.ndarray, K: np.ndarray, points2D: np.ndarray, points3D: np.ndarray) -> np.ndarray:
    return np.linalg.norm(project(points3D, K, c2w)[0] - points2D, axis=1)


def refine_by_reprojection(phone_c2w: np.ndarray, details: dict[int, dict], K: np.ndarray, fps: float,
                           parameters: dict, smoothness: float, robust_px: float = 2.0) -> tuple[np.ndarray, dict]:
    """Refine yaw, translation and the drift knots on the reprojection of the scene points
    matched in every registered frame (robust, in pixels), keeping the drift smooth."""
    from scipy.optimize import least_squares

    times = np.arange(len(phone_c2w)) / fps
    knots, scale = parameters["knots"], parameters["scale"]
    frames = np.array([f for f in sorted(details) if f in set(parameters["inlier_frames"].tolist())])
    pts2d = [details[f]["points2D"] for f in frames]
    pts3d = [details[f]["points3D"] for f in frames]

    def cameras(params, at):
        yaw_, t = params[0], params[1:4]
        knot_offsets = params[4:].reshape(-1, 3)
        offsets = offsets_at(knots, knot_offsets, times[at])
        c2w = phone_c2w[at].copy()
        c2w[:, :3, :3] = rot_z(yaw_) @ phone_c2w[at, :3, :3]
        c2w[:, :3, 3] = scale * phone_c2w[at, :3, 3] @ rot_z(yaw_).T + t + offsets
        return c2w

    def residuals(params):
        c2w = cameras(params, frames)
        errors = [(project(p3, K, cam)[0] - p2).ravel() for cam, p2, p3 in zip(c2w, pts2d, pts3d)]
        knot_offsets = params[4:].reshape(-1, 3)
        smooth = np.diff(knot_offsets, n=2, axis=0).ravel() * np.sqrt(smoothness) * 1000 if len(knot_offsets) > 2 else []
        return np.concatenate(errors + [np.asarray(smooth)])

    start = np.concatenate([[parameters["yaw"]], parameters["translation"], parameters["knot_offsets"].ravel()])
    n_points = sum(len(p) for p in pts2d)

    def point_errors(params):
        return np.linalg.norm(residuals(params)[: 2 * n_points].reshape(-1, 2), axis=1)

    result = least_squares(residuals, start, loss="soft_l1", f_scale=robust_px, x_scale="jac", max_nfev=50)
    refined = cameras(result.x, np.arange(len(phone_c2w)))
    return refined, {"reprojection_px_before_refinement": float(np.median(point_errors(start))),
                     "reprojection_px_after_refinement": float(np.median(point_errors(result.x))),
                     "refined_yaw_deg": float(np.degrees(result.x[0]))}
