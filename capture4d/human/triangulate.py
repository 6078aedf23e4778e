"""Triangulation of keypoints (COCO-17 and the feet) from calibrated views over a whole sequence.

1. Left/right repair: per frame, each view but the first is tried as given and with left
   and right exchanged; the flip wins only when it reprojects clearly better on the same
   joints (a trial with too few comparable joints never wins). A frame that every view
   labelled mirrored is found against its neighbours in time.
2. Start: a confidence-weighted DLT per joint and frame from every detection above
   ``floor_conf`` (no hard 0.6 cut: a real detector's confidences cluster at 0.55-0.70).
   A start behind a camera or far off its detections is replaced by interpolation in time.
3. Refinement of all keypoints together, Gauss-Newton on the normal equations, linear in
   frames: reprojection weighted by confidence under a Huber kernel that ends at the gate (a
   wrong detection stops pulling), bone lengths held near their median over the
   sequence, and a prior on each joint's acceleration in m/s^2 (fps-independent). Single-view
   detections count too: the time prior gives their depth. Stops on convergence.
4. Status per joint-frame: kept when at least two views agree with it (reprojection below
   ``gate_px``), or when it is within ``max_gap_s`` of such a frame (one view, or none, and
   the time prior in between); otherwise dropped, with the reason counted.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.linalg import lapack
from scipy.sparse.linalg import LinearOperator, cg

from ..body.skeleton import KEYPOINT_FLIP
from ..geometry import dlt, project_points
from ..logs import Progress
from ..settings import Triangulate

# Bones whose length stays constant over a sequence (KEYPOINTS indices); each foot: ankle to
# heel and big toe, heel to big toe, big to small toe.
BONES = (
    (5, 7),
    (7, 9),
    (6, 8),
    (8, 10),
    (11, 13),
    (13, 15),
    (12, 14),
    (14, 16),
    (5, 6),
    (11, 12),
    (5, 11),
    (6, 12),
    (1, 3),
    (2, 4),
    (0, 1),
    (0, 2),
    (15, 19),
    (15, 17),
    (19, 17),
    (17, 18),
    (16, 22),
    (16, 20),
    (22, 20),
    (20, 21),
)
FLIP = list(KEYPOINT_FLIP)
SIDED = np.array([j != f for j, f in enumerate(KEYPOINT_FLIP)])
# Why a joint-frame was kept or dropped (the ``status`` codes, in this order).
KEPT = ("two_views", "one_view_in_time", "filled_in_time")
DROPPED = ("not_detected", "below_floor_conf", "one_view_only", "views_disagree")
STATUS = KEPT + DROPPED


def triangulate_keypoints(keypoints: np.ndarray, P: np.ndarray, fps: float, settings: Triangulate) -> dict:
    """keypoints (V, T, J, 3) with confidences, projections P (V, T, 3, 4) -> joints (T, J, 3) and figures:
    valid and status (T, J), confidence (T, J: the mean of the agreeing views'), residual_px (V, T, J),
    swapped (V, T), joints_dlt (the plain weighted DLT), the repaired keypoints, the status counts."""
    keypoints, swapped = repair_swaps(keypoints, P, settings.floor_conf)
    conf = keypoints[..., 2]
    weights = np.where(conf > settings.floor_conf, conf, 0.0)
    plain = dlt(P, keypoints[..., :2], weights)
    # A view whose detections sit consistently off the others' (its calibration, the detector's
    # view of a joint) is not an outlier: its kernel and gate start from its median residual.
    errors = _errors(P, keypoints, plain).reshape(len(P), -1)
    offset = np.nan_to_num(_masked_median(errors, (weights > 0).reshape(len(P), -1)))
    gate = settings.gate_px + offset[:, None, None]
    start = np.where(_plausible(plain, keypoints, weights, P, 2 * gate)[..., None], plain, np.nan)
    joints, info = refine(start, keypoints, weights, P, fps, settings, offset)
    residual = np.where(weights > 0, _errors(P, keypoints, joints), np.nan)
    agree = (weights > 0) & (residual < gate)
    status = _status(agree, residual, conf, settings.max_gap_s * fps)
    valid = status < len(KEPT)
    confidence = np.where(valid, np.sum(np.where(agree, conf, 0), 0) / np.maximum(agree.sum(0), 1), 0.0)
    counts = np.bincount(status.ravel(), minlength=len(STATUS))
    return {
        "joints": joints,
        "valid": valid,
        "confidence": confidence,
        "residual_px": residual,
        "swapped": swapped,
        "joints_dlt": plain,
        "keypoints": keypoints,
        "status": status,
        "status_names": np.array(STATUS),
        "status_counts": counts,
        "view_offset_px": offset,
        **info,
    }


def repair_swaps(
    keypoints: np.ndarray, P: np.ndarray, floor_conf: float, min_joints: int = 3, ratio: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """Keypoints with left and right exchanged where a view (or every view) had them swapped, and
    (V, T) which view-frames were exchanged."""
    keypoints = keypoints.copy()
    swapped = np.zeros(keypoints.shape[:2], bool)
    for v in range(1, len(keypoints)):
        flipped = keypoints.copy()
        flipped[v] = keypoints[v][:, FLIP]
        errors = [_trial_errors(kp, P, floor_conf) for kp in (keypoints, flipped)]
        # Compare the trials on the same sided joints, those both can triangulate.
        common = np.isfinite(errors[0]) & np.isfinite(errors[1]) & SIDED
        scores = [_masked_median(e, common) for e in errors]
        better = (common.sum(1) >= min_joints) & (scores[1] < ratio * scores[0])
        keypoints[v, better] = flipped[v, better]
        swapped[v] = better
    weights = np.where(keypoints[..., 2] > floor_conf, keypoints[..., 2], 0.0)
    mirrored = _mirrored_frames(dlt(P, keypoints[..., :2], weights), min_joints, ratio)
    keypoints[:, mirrored] = keypoints[:, mirrored][:, :, FLIP]
    swapped[:, mirrored] = ~swapped[:, mirrored]
    return keypoints, swapped


def _trial_errors(keypoints, P, floor_conf):
    """(T, J) worst view's reprojection error of the weighted DLT; NaN where fewer than two views see a joint."""
    weights = np.where(keypoints[..., 2] > floor_conf, keypoints[..., 2], 0.0)
    points = dlt(P, keypoints[..., :2], weights)
    errors = np.where(weights > 0, _errors(P, keypoints, points), 0.0)
    return errors.max(0)


def _masked_median(values, mask):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # frames with nothing to compare are NaN
        return np.nanmedian(np.where(mask, values, np.nan), axis=1)


def _errors(P, keypoints, points):
    return np.linalg.norm(project_points(points[None], P) - keypoints[..., :2], axis=-1)


def _mirrored_frames(points: np.ndarray, min_joints: int, ratio: float, half_window: int = 7) -> np.ndarray:
    """Frames whose left/right labelling disagrees with the median of their neighbours."""
    padded = np.pad(points, ((half_window, half_window), (0, 0), (0, 0)), constant_values=np.nan)
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half_window + 1, axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN joints are expected
        reference = np.nanmedian(windows, axis=-1)
    direct = np.linalg.norm(points - reference, axis=-1)
    flipped = np.linalg.norm(points[:, FLIP] - reference, axis=-1)
    common = np.isfinite(direct) & np.isfinite(flipped) & SIDED
    return (common.sum(1) >= min_joints) & (_masked_median(flipped, common) < ratio * _masked_median(direct, common))


def _plausible(points, keypoints, weights, P, max_px):
    """Starts in front of every camera that sees them and within ``max_px`` of every detection."""
    depth = np.einsum("vti,tji->vtj", P[:, :, 2, :3], np.nan_to_num(points)) + P[:, :, None, 2, 3]
    errors = _errors(P, keypoints, np.nan_to_num(points))
    seen = weights > 0
    return np.isfinite(points).all(-1) & np.all(~seen | (depth > 0), 0) & np.all(~seen | (errors < max_px), 0)


def _status(agree, residual, conf, max_gap):
    """(T, J) index into STATUS of each joint-frame."""
    detected = np.isfinite(residual)  # above floor_conf
    two = agree.sum(0) >= 2
    near = _frames_to(two) <= max_gap
    status = np.select(
        [two, near & (agree.sum(0) == 1), near, (conf <= 0).all(0), ~detected.any(0), detected.sum(0) < 2],
        range(len(STATUS) - 1),
        default=len(STATUS) - 1,
    )
    return status


def _frames_to(mask: np.ndarray) -> np.ndarray:
    """(T, J) frames from each joint-frame to the nearest True of its joint (inf when none)."""
    t = np.arange(len(mask))[:, None].astype(float)
    before = np.maximum.accumulate(np.where(mask, t, -np.inf), axis=0)
    after = np.minimum.accumulate(np.where(mask, t, np.inf)[::-1], axis=0)[::-1]
    return np.minimum(t - before, after - t)


def refine(
    start: np.ndarray,
    keypoints: np.ndarray,
    weights: np.ndarray,
    P: np.ndarray,
    fps: float,
    settings: Triangulate,
    offset_px: np.ndarray | None = None,
) -> tuple[np.ndarray, dict]:
    """All keypoints (T, J, 3) refined together from ``start`` (NaN: no start, interpolated first);
    ``offset_px`` (V,): each view's typical residual, added to its kernel's scale and its gate.

    Cost: sum over detections of conf * Huber(reprojection / sigma_px) + bones + acceleration,
    minimised by Levenberg-Marquardt on the sparse normal equations."""
    frames, joints = start.shape[:2]
    known = np.isfinite(start).all(-1)
    x = _fill_invalid(start, known)
    offset_px = np.zeros(len(P)) if offset_px is None else offset_px
    problem = _Problem(keypoints[..., :2], weights, P, fps, settings, _bone_targets(start, known), x.copy(), offset_px)
    cost = problem.cost(x)
    iterations, converged = 0, False
    progress = Progress("triangulate: refinement", settings.iterations)
    while iterations < settings.iterations and not converged:
        progress(iterations, cost=cost)
        iterations += 1
        step = problem.solve(*problem.normal_equations(x), damping=1e-3)
        # Backtracking along the Gauss-Newton step: a cost costs far less than a solve.
        for _ in range(6):
            trial = problem.cost(x + step)
            if trial <= cost:
                break
            step = step / 2
        else:  # no step along it lowers the cost: at the minimum
            converged = True
            break
        converged = cost - trial <= settings.tolerance * cost
        x, cost = x + step, trial
    progress.done(iterations, cost=cost)
    return x, {"iterations": iterations, "converged": converged}


def _bone_targets(start, known):
    """Median length of each bone over the frames where both its ends have a start; NaN if never."""
    bones = np.array(BONES)
    lengths = np.linalg.norm(start[:, bones[:, 0]] - start[:, bones[:, 1]], axis=-1)
    both = known[:, bones[:, 0]] & known[:, bones[:, 1]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(np.where(both, lengths, np.nan), axis=0)


class _Problem:
    """Residuals and Gauss-Newton normal equations of the refinement, applied without a matrix.

    H = per joint-frame 3x3 blocks (reprojection, both ends of each bone, the pull to the start)
      + the bones' coupling between joints of a frame + the temporal differences.
    Without the bones' coupling, H in joint-major order is banded (a joint's coordinates and its
    two neighbours in time on each side): its banded Cholesky factor preconditions conjugate
    gradients on the whole H. Every part is linear in frames.
    """

    band = 6  # two frames of three coordinates

    def __init__(self, pixels, weights, P, fps, s: Triangulate, bone_targets, start, offset_px):
        self.pixels, self.weights, self.P, self.s, self.start = pixels, weights, P, s, start
        # Huber up to the kernel's scale, linear up to the gate, constant beyond: a wrong detection
        # beyond the gate stops pulling at all.
        self.huber = ((s.robust_px + offset_px) / s.sigma_px)[:, None, None]
        self.gate = np.maximum((s.gate_px + offset_px) / s.sigma_px, self.huber[:, 0, 0])[:, None, None]
        keep = np.isfinite(bone_targets)
        self.bones, self.targets = np.array(BONES)[keep].reshape(-1, 2), bone_targets[keep]
        frames, joints = pixels.shape[1:3]
        # bone -> joint incidence of each bone's first and second end
        self.ends = [np.eye(joints)[:, self.bones[:, e]] for e in (0, 1)]
        # Temporal priors as differences over time (coefficients, scale): the acceleration.
        self.temporal = [
            (c, scale) for c, scale in ((np.array([1.0, -2.0, 1.0]), fps**2 / s.accel_sigma_mps2),) if frames >= len(c)
        ]
        # The temporal part of H in upper banded storage, joint-major (column = (joint, frame, coordinate)).
        self.time_band = np.zeros((self.band + 1, joints, frames, 3))
        for coeff, scale in self.temporal:
            span = len(coeff)
            for p in range(span):
                for q in range(p, span):
                    band = self.time_band[self.band - 3 * (q - p)]
                    band[:, q : frames - span + 1 + q] += coeff[p] * coeff[q] * scale**2
        self.time_band = self.time_band.reshape(self.band + 1, -1)
        # Where each 3x3 block entry (i <= k) goes in the banded storage, joint-major.
        i, k = np.triu_indices(3)
        column = (np.arange(joints)[None, :, None] * frames + np.arange(frames)[:, None, None]) * 3 + k
        self.block_ik = i, k
        self.block_slots = ((self.band - (k - i)) * joints * frames * 3 + column).ravel()

    @staticmethod
    def _difference(x, coeff, scale):
        span = len(coeff)
        return scale * sum(c * x[p : len(x) - span + 1 + p] for p, c in enumerate(coeff))

    def _reprojection(self, x):
        """Pixels (V, T, J, 2), depth (V, T, J) and normalised residuals of every detection."""
        cam = np.matmul(x[None], np.swapaxes(self.P[..., :3], -1, -2)) + self.P[:, :, None, :, 3]
        depth = cam[..., 2]
        ok = (self.weights > 0) & (depth > 1e-3)
        with np.errstate(divide="ignore", invalid="ignore"):
            pix = cam[..., :2] / depth[..., None]
        r = np.where(ok[..., None], (pix - self.pixels) / self.s.sigma_px, 0.0)
        return pix, depth, ok, r

    def cost(self, x) -> float:
        _, _, ok, r = self._reprojection(x)
        norm = np.where(ok, np.sqrt((r**2).sum(-1)), np.inf)  # behind a camera: beyond the gate
        k, g = self.huber, self.gate
        value = 0.5 * np.sum(self.weights * np.where(norm <= k, norm**2, 2 * k * np.minimum(norm, g) - k**2))
        if len(self.bones):
            length = np.linalg.norm(x[:, self.bones[:, 0]] - x[:, self.bones[:, 1]], axis=-1)
            value += 0.5 * np.sum(((length - self.targets) / self.s.bone_sigma_m) ** 2)
        for coeff, scale in self.temporal:
            value += 0.5 * np.sum(self._difference(x, coeff, scale) ** 2)
        value += 0.5 * np.sum(((x - self.start) / self.s.start_sigma_m) ** 2)
        return float(value)

    def normal_equations(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(blocks (T, J, 3, 3), bones' u u^T (T, B, 3, 3), gradient (T, J, 3)) at x."""
        pix, depth, ok, r = self._reprojection(x)
        norm = np.sqrt((r**2).sum(-1))
        w = np.where(
            ok & (norm <= self.gate), self.weights * np.minimum(1.0, self.huber / np.maximum(norm, 1e-12)), 0.0
        )  # IRLS weights of the kernel
        with np.errstate(divide="ignore", invalid="ignore"):
            # d pixel / d X: (P_row - pixel * P_2) / depth, divided by sigma_px for normalised residuals
            jac = self.P[:, :, None, :2, :3] - pix[..., :, None] * self.P[:, :, None, None, 2, :3]
            jac = np.where(ok[..., None, None], jac * (np.sqrt(w) / (depth * self.s.sigma_px))[..., None, None], 0.0)
        blocks = np.einsum("vtjai,vtjak->tjik", jac, jac) + np.eye(3) / self.s.start_sigma_m**2
        grad = np.einsum("vtjai,vtja->tji", jac, r * np.sqrt(w)[..., None])
        grad += (x - self.start) / self.s.start_sigma_m**2
        uu = np.zeros((len(x), 0, 3, 3))
        if len(self.bones):
            d = x[:, self.bones[:, 0]] - x[:, self.bones[:, 1]]
            length = np.linalg.norm(d, axis=-1)
            u = d / np.maximum(length, 1e-9)[..., None] / self.s.bone_sigma_m
            res = ((length - self.targets) / self.s.bone_sigma_m)[..., None] * u
            uu = u[..., :, None] * u[..., None, :]  # (T, B, 3, 3)
            both = self.ends[0] + self.ends[1]
            blocks += np.matmul(both, uu.reshape(len(x), -1, 9)).reshape(blocks.shape)
            grad += np.matmul(self.ends[0] - self.ends[1], res)
        for coeff, scale in self.temporal:
            res = self._difference(x, coeff, scale) * scale
            for p, c in enumerate(coeff):
                grad[p : len(x) - len(coeff) + 1 + p] += c * res
        return blocks, uu, grad

    def _apply(self, blocks, uu, v):
        """H v, for v (T, J, 3)."""
        out = np.einsum("tjik,tjk->tji", blocks, v)
        if uu.shape[1]:
            first, second = (np.matmul(e.T, v) for e in self.ends)
            out -= np.matmul(self.ends[0], np.einsum("tbik,tbk->tbi", uu, second))
            out -= np.matmul(self.ends[1], np.einsum("tbik,tbk->tbi", uu, first))
        for coeff, scale in self.temporal:
            res = self._difference(v, coeff, scale) * scale
            for p, c in enumerate(coeff):
                out[p : len(v) - len(coeff) + 1 + p] += c * res
        return out

    def solve(self, blocks, uu, grad, damping):
        """The Gauss-Newton step for the normal equations with Levenberg-Marquardt damping."""
        frames, joints = grad.shape[:2]
        band = self.time_band.copy()
        i, k = self.block_ik
        band.flat[self.block_slots] += blocks[..., i, k].ravel()
        # Damping, and a trace of a floor for joints that no detection ever pins down.
        extra = damping * band[-1] + 1e-9 * np.median(band[-1])
        band[-1] += extra
        extra = extra.reshape(joints, frames, 3).transpose(1, 0, 2)
        factor, info = lapack.dpbtrf(band)
        if info:
            raise np.linalg.LinAlgError("the refinement's normal equations are not positive definite")

        def precondition(v):
            z = v.reshape(frames, joints, 3).transpose(1, 0, 2).ravel()
            z = lapack.dpbtrs(factor, z)[0]
            return z.reshape(joints, frames, 3).transpose(1, 0, 2).ravel()

        def apply(v):
            v = v.reshape(frames, joints, 3)
            return (self._apply(blocks, uu, v) + extra * v).ravel()

        n = grad.size
        step, _ = cg(
            LinearOperator((n, n), apply), -grad.ravel(), M=LinearOperator((n, n), precondition), rtol=1e-2, maxiter=100
        )  # an inexact step: the outer loop corrects it
        return step.reshape(grad.shape)


def _fill_invalid(points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Linear interpolation over time of joints without a start (held at the ends); a joint
    never started follows the centre of the others."""
    out = np.array(points, float)
    t = np.arange(len(points))
    any_frame = valid.any(1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        centre = np.nanmean(np.where(valid[..., None], points, np.nan), axis=1)
    for k in range(3):
        centre[:, k] = np.interp(t, t[any_frame], centre[any_frame, k]) if any_frame.any() else 0.0
    for j in range(points.shape[1]):
        good = valid[:, j]
        for k in range(3):
            out[:, j, k] = np.interp(t, t[good], points[good, j, k]) if good.any() else centre[:, k]
    return out
