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


def person_region(shape: tuple[int, int], box: np.ndarray | None, mask: np.ndarray | None,
                  pad_px: int = 15) -> np.ndarray:
    """Pixels to keep scene features away from: the person's mask, or else its box, padded."""
    region = np.zeros(shape, bool)
    if mask is not None and mask.any():
        region = cv2.dilate(mask.astype(np.uint8), np.ones((2 * pad_px + 1, 2 * pad_px + 1), np.uint8)) > 0
    elif box is not None and np.any(box):
        x0, y0, x1, y1 = np.round(box).astype(int)
        region[max(y0 - pad_px, 0):y1 + pad_px + 1, max(x0 - pad_px, 0):x1 + pad_px + 1] = True
    return region


def register_frame(image: np.ndarray, person: np.ndarray, K: np.ndarray, bank: SceneBank, extractor,
                   ratio: float, max_error_px: float, min_inliers: int) -> dict | None:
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


@dataclass
class ViewFit:
    """One phone's trajectory fit: what the joint refinement starts from."""

    phone_c2w: np.ndarray  # (T, 4, 4) the phone's own poses per synchronised frame
    details: dict[int, dict]  # registered frame -> {"points2D", "points3D"} (RANSAC inliers)
    K: np.ndarray
    parameters: dict  # from align_trajectory


def _view_cameras(fit: ViewFit, params: np.ndarray, times: np.ndarray) -> np.ndarray:
    yaw, t, knot_offsets = params[0], params[1:4], params[4:].reshape(-1, 3)
    c2w = fit.phone_c2w.copy()
    c2w[:, :3, :3] = rot_z(yaw) @ fit.phone_c2w[:, :3, :3]
    c2w[:, :3, 3] = (fit.parameters["scale"] * fit.phone_c2w[:, :3, 3] @ rot_z(yaw).T + t
                     + offsets_at(fit.parameters["knots"], knot_offsets, times))
    return c2w


def refine_cameras(fits: list[ViewFit], fps: float, smoothness: float, keypoints: np.ndarray | None = None,
                   human_weight: float = 0.1, min_conf: float = 0.6, every: int = 5,
                   robust_px: float = 2.0) -> tuple[list[np.ndarray], dict]:
    """Refine every view's yaw, translation and drift knots together on

    - the reprojection of the scene points matched in each registered frame, and
    - when ``keypoints`` (V, T, J, 3) are given, the two-view consistency of the human:
      joints both views see (confidence >= ``min_conf``, every ``every``-th frame) are
      triangulated with the current cameras and their reprojection error counts, scaled
      by ``human_weight`` (detections are noisier than SIFT points),

    robustly (soft L1, pixels), with the drift kept smooth. Returns the cameras per view
    and a report of the residuals before and after.
    """
    from scipy.optimize import least_squares

    from ..geometry import dlt, project_points, projection_matrices

    times = np.arange(len(fits[0].phone_c2w)) / fps
    frames, pts2d, pts3d = [], [], []
    for fit in fits:
        inliers = set(fit.parameters["inlier_frames"].tolist())
        kept = [f for f in sorted(fit.details) if f in inliers]
        frames.append(np.array(kept, dtype=int))
        pts2d.append([fit.details[f]["points2D"] for f in kept])
        pts3d.append([fit.details[f]["points3D"] for f in kept])
    sizes = [4 + fit.parameters["knot_offsets"].size for fit in fits]
    splits = np.cumsum(sizes)[:-1]
    human_frames = np.arange(0, len(times), every)
    if keypoints is not None:
        conf = keypoints[:, human_frames][..., 2]
        weights = np.where(conf >= min_conf, conf, 0.0)
        both = (weights > 0).all(0)

    def scene_errors(cams):
        return [reprojection_px(cams[v][f], fit.K, p2, p3)
                for v, fit in enumerate(fits) for f, p2, p3 in zip(frames[v], pts2d[v], pts3d[v])]

    def human_errors(cams):
        P = np.stack([projection_matrices(fit.K, cams[v][human_frames]) for v, fit in enumerate(fits)])
        points = dlt(P, keypoints[:, human_frames, :, :2], weights)
        errors = [np.linalg.norm(project_points(P[v], np.nan_to_num(points)) - keypoints[v, human_frames, :, :2], axis=-1)
                  for v in range(len(fits))]
        return np.stack(errors)[:, both]

    def residuals(params):
        per_view = np.split(params, splits)
        cams = [_view_cameras(fit, x, times) for fit, x in zip(fits, per_view)]
        out = []
        for v, fit in enumerate(fits):
            c2w = cams[v][frames[v]]
            out += [(project(p3, fit.K, cam)[0] - p2).ravel() for cam, p2, p3 in zip(c2w, pts2d[v], pts3d[v])]
            knot_offsets = per_view[v][4:].reshape(-1, 3)
            if len(knot_offsets) > 2:
                out.append(np.diff(knot_offsets, n=2, axis=0).ravel() * np.sqrt(smoothness) * 1000)
        if keypoints is not None and both.any():
            out.append(human_weight * human_errors(cams).ravel())
        return np.concatenate(out)

    start = np.concatenate([np.concatenate([[f.parameters["yaw"]], f.parameters["translation"],
                                            f.parameters["knot_offsets"].ravel()]) for f in fits])

    def report(params, tag):
        cams = [_view_cameras(fit, x, times) for fit, x in zip(fits, np.split(params, splits))]
        out = {f"scene_reprojection_px_{tag}": float(np.median(np.concatenate(scene_errors(cams))))}
        if keypoints is not None and both.any():
            out[f"human_two_view_px_{tag}"] = float(np.median(human_errors(cams)))
        return cams, out

    _, summary = report(start, "before")
    result = least_squares(residuals, start, loss="soft_l1", f_scale=robust_px, x_scale="jac", max_nfev=50)
    cams, after = report(result.x, "after")
    summary.update(after)
    summary["yaw_deg"] = [float(np.degrees(x[0])) for x in np.split(result.x, splits)]
    return cams, summary
