"""Rigid-body geometry in the project's conventions (DESIGN §3).

World: right-handed, metres, Z up. Cameras: camera-to-world ``c2w`` 4x4 with OpenCV
axes (x right, y down, z forward).
"""

from __future__ import annotations

import numpy as np

# nerfstudio / OpenGL camera axes (x right, y up, z back) -> OpenCV axes.
OPENGL_TO_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])


def rot_z(angle) -> np.ndarray:
    """Rotation(s) about z by ``angle`` (a scalar or an array (...,)) -> (..., 3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    zero, one = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1), np.stack([zero, zero, one], -1)], -2)


def rigid(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """A 4x4 transform from a 3x3 rotation and a translation."""
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


def look_at(
    eye: np.ndarray, target: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0]), roll: float = 0.0
) -> np.ndarray:
    """Camera-to-world (OpenCV axes) of a camera at ``eye`` looking at ``target``."""
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rotation = np.stack([right, down, forward], axis=1)
    if roll:
        c, s = np.cos(roll), np.sin(roll)
        rotation = rotation @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return rigid(rotation, eye)


def invert(transform: np.ndarray) -> np.ndarray:
    """Inverse of rigid 4x4 transforms (..., 4, 4)."""
    rot = transform[..., :3, :3]
    out = np.zeros_like(transform)
    out[..., :3, :3] = np.swapaxes(rot, -1, -2)
    out[..., :3, 3] = -np.einsum("...ji,...j->...i", rot, transform[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def world_to_camera(points: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """World points (..., N, 3) in the OpenCV axes of cameras ``c2w`` (..., 4, 4): R^T (p - t)."""
    return np.einsum("...ji,...nj->...ni", c2w[..., :3, :3], points - c2w[..., None, :3, 3])


def project(points: np.ndarray, K: np.ndarray, c2w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (..., N, 2) and depth (..., N) of world points (..., N, 3) in cameras ``c2w``
    (..., 4, 4): one camera and (N, 3) points, or a camera per row of points."""
    cam = world_to_camera(points, c2w)
    pix = cam @ K.T
    with np.errstate(divide="ignore", invalid="ignore"):
        pix = pix[..., :2] / pix[..., 2:3]
    return pix, cam[..., 2]


def reprojection_px(points: np.ndarray, K: np.ndarray, c2w: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Distance (..., N) in pixels between world points (..., N, 3) seen by ``c2w`` (..., 4, 4) and
    observed ``pixels`` (..., N, 2+)."""
    return np.linalg.norm(project(points, K, c2w)[0] - pixels[..., :2], axis=-1)


def scan_reprojection_px(
    c2w: np.ndarray, K: np.ndarray, point_frame: np.ndarray, points2D: np.ndarray, points3D: np.ndarray
) -> float:
    """Median reprojection (px) of scan points that a view's frames matched, each through its own
    frame's camera: ``c2w`` (T, 4, 4) per frame, ``point_frame`` (N,) the row of ``c2w`` each
    match belongs to (rows outside 0..T-1 are left out)."""
    inside = (point_frame >= 0) & (point_frame < len(c2w))
    errors = reprojection_px(points3D[inside, None], K, c2w[point_frame[inside]], points2D[inside, None])
    return float(np.median(errors))


def pixel_corner_intrinsics(K: np.ndarray) -> np.ndarray:
    """``K`` for tools whose first pixel's centre is at (0.5, 0.5) (COLMAP, Open3D's ray
    casting) from this project's ``K``, whose first pixel's centre is at (0, 0) (OpenCV)."""
    shifted = np.array(K, float)
    shifted[:2, 2] += 0.5
    return shifted


def projection_matrices(K: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """(T, 3, 4) projection matrices K [R | t] from camera-to-world poses (T, 4, 4)."""
    return np.einsum("ij,tjk->tik", K, invert(c2w)[:, :3, :])


def project_points(points: np.ndarray, P: np.ndarray) -> np.ndarray:
    """(..., J, 2) pixels of points (..., J, 3) through projection matrices (..., 3, 4), one per frame."""
    pix = np.einsum("...ik,...jk->...ji", P[..., :3], points) + P[..., None, :, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        return pix[..., :2] / pix[..., 2:3]


def dlt(P: np.ndarray, keypoints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted DLT. P (V, T, 3, 4), keypoints (V, T, J, 2), weights (V, T, J) -> (T, J, 3).

    Each view adds the rows x P_3 - P_1 and y P_3 - P_2, scaled by its weight; the point is their
    least-squares solution with the homogeneous coordinate fixed to 1 (a 3x3 solve per point,
    where the SVD of the homogeneous form costs ten times as much for people at finite depth).
    A joint with fewer than two views of weight above zero is NaN."""
    rows = keypoints[..., :, None] * P[:, :, None, 2:3, :] - P[:, :, None, :2, :]  # (V, T, J, 2, 4)
    rows = rows * weights[..., None, None]
    normal = np.einsum("vtjai,vtjak->tjik", rows, rows)  # (T, J, 4, 4)
    seen = (weights > 0).sum(0) >= 2
    normal[~seen, :3, :3] = np.eye(3)  # placeholders, set to NaN below
    normal[..., :3, :3] += 1e-12 * np.trace(normal, axis1=-2, axis2=-1)[..., None, None] * np.eye(3)  # parallel rays
    points = np.linalg.solve(normal[..., :3, :3], -normal[..., :3, 3:])[..., 0]
    points[~seen] = np.nan
    return points


def umeyama(source: np.ndarray, target: np.ndarray, with_scale: bool = True):
    """Least-squares similarity with target ~ s R source + t (Umeyama 1991).

    Returns (s, R, t). ``with_scale=False`` fixes s = 1.
    """
    mu_s, mu_t = source.mean(0), target.mean(0)
    xs, xt = source - mu_s, target - mu_t
    cov = xt.T @ xs / len(source)
    u, d, vt = np.linalg.svd(cov)
    sign = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        sign[2, 2] = -1
    rotation = u @ sign @ vt
    scale = np.trace(np.diag(d) @ sign) / xs.var(0).sum() if with_scale else 1.0
    translation = mu_t - scale * rotation @ mu_s
    return scale, rotation, translation


def rotation_angle_deg(r_a: np.ndarray, r_b: np.ndarray) -> np.ndarray:
    """Angle of the relative rotation between (..., 3, 3) rotation matrices, in degrees."""
    rel = np.swapaxes(r_a, -1, -2) @ r_b
    cos = (np.trace(rel, axis1=-2, axis2=-1) - 1) / 2
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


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
