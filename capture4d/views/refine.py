"""Both phones' trajectories refined together: the scene points each registered frame matched,
reprojected, and the two-view consistency of the performer's keypoints."""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass

import numpy as np

from ..geometry import project
from ..logs import Progress
from .drift import drifted_cameras, offsets_at

log = logging.getLogger(__name__)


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


@dataclass(frozen=True)
class HumanTerm:
    """The two-view consistency of the performer: ``keypoints`` (V, T, J, 3) of both views, the joints
    both see with confidence >= ``min_conf`` on every ``every``-th frame, their reprojection scaled
    by ``weight``; keypoint frame ``i`` is row ``rows[v][i]`` of view ``v``'s trajectory (None:
    row ``i``)."""

    keypoints: np.ndarray
    weight: float
    min_conf: float
    every: int = 5
    rows: list[np.ndarray] | None = None


class _JointRefinement:
    """The least-squares problem of refine_cameras: all views' parameters in one vector (per view:
    yaw, translation, knot offsets, knot rotations), its residuals and their sparsity."""

    def __init__(self, fits: list[ViewFit], fps: float, smoothness: float, human: HumanTerm | None, points: int):
        keypoints = None if human is None else human.keypoints
        self.fits, self.smoothness, self.keypoints = fits, smoothness, keypoints
        self.human_weight = 0.0 if human is None else human.weight
        self.times = [np.arange(len(fit.phone_c2w)) / fps for fit in fits]
        self.frames, self.point_row, self.pts2d, self.pts3d = _scene_matches(fits, points)
        self.n_knots = [len(fit.parameters["knots"]) for fit in fits]
        self.splits = np.cumsum([4 + 6 * k for k in self.n_knots])[:-1]
        self.first = np.concatenate([[0], self.splits])
        self.human = False
        if human is not None:
            self.human_frames = np.arange(0, human.keypoints.shape[1], human.every)
            self.rows = [
                self.human_frames if human.rows is None else np.asarray(human.rows[v])[self.human_frames]
                for v in range(len(fits))
            ]
            conf = human.keypoints[:, self.human_frames][..., 2]
            self.weights = np.where(conf >= human.min_conf, conf, 0.0)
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
            project(self.pts3d[v][:, None], fit.K, cams[v][0][self.point_row[v]])[0][:, 0] - self.pts2d[v]
            for v, fit in enumerate(self.fits)
        ]

    def human_errors(self, cams):
        from ..geometry import dlt, project_points, projection_matrices

        assert self.keypoints is not None
        observed = self.keypoints[:, self.human_frames, :, :2]
        P = np.stack([projection_matrices(fit.K, cams[v][1]) for v, fit in enumerate(self.fits)])
        points = dlt(P, observed, self.weights)
        errors = [
            np.linalg.norm(project_points(np.nan_to_num(points), P[v]) - observed[v], axis=-1)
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


# The refinement stops once a step gains less than this share of its cost: at scipy's default
# (1e-8) it runs to its step cap while the cameras no longer move.
REFINE_TOLERANCE = 1e-6


def refine_trajectories(
    fits: list[ViewFit],
    fps: float,
    smoothness: float,
    human: HumanTerm | None,
    robust_px: float = 2.0,
    points_per_frame: int = 150,
) -> tuple[list[np.ndarray], dict]:
    """Refine every view's yaw, translation and drift (centre offset and rotation knots) together on

    - the reprojection of the scene points matched in each registered frame (at most
      ``points_per_frame`` of them, spread over the frame's matches), and
    - with ``human``, the two-view consistency of the performer: joints both views see are
      triangulated with the current cameras and their reprojection error counts, scaled
      (detections are noisier than SIFT points),

    robustly (soft L1, pixels), with the drift kept smooth, until a step gains less than
    REFINE_TOLERANCE of the cost. Returns the cameras per view (one per row of its
    ``phone_c2w``) and a report of the residuals before and after.
    """
    from scipy.optimize import least_squares

    problem = _JointRefinement(fits, fps, smoothness, human, points_per_frame)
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
