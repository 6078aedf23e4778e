"""A phone's own trajectory fitted to its frames registered in the scene.

Both worlds are metric and gravity-aligned, so the fit is yaw and translation (and scale
when asked), in closed form inside RANSAC. A phone's visual-inertial odometry drifts, in
heading most (its gravity-free axis), a little in tilt, and in position, so one rigid
transform is not enough: a smooth, low-frequency correction of each camera's centre and of
its rotation (knots every second or so, linear in between) is fitted to the registered
frames by robust, smoothness-penalised least squares that leaves out a frame whose
registration disagrees with it; the residuals are reported before and after.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..geometry import fit_yaw_translation, rot_z, rotation_angle_deg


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
    outlier_m: float,
    outlier_deg: float,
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
