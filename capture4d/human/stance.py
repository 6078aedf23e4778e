"""Foot contact from the triangulated 3D keypoints alone, independent of any body fit.

A foot point (heel or big toe, or the ankle where a detector gives no feet) is in contact
while it is slow and low over the scene's surface, with hysteresis in both directions of
time: a contact holds a frame below ``speed_on`` and ``height_on``, and lasts, before and
after it, while the point stays below ``speed_off`` and ``height_off``; runs shorter than
``min_s`` are dropped. Height counts from the surface under the point (the
feet's ground of the height map, so a step onto a box is a stance on the box), less the
point's own resting clearance: its median over the frames where it is slow (below
``speed_on``; the 5th percentile of all frames for a point that never is). A heel keypoint
sits a centimetre or two above the floor, an ankle seven, and a detector's keypoints may be
biased by more: MediaPipe can read a big toe well above its lowest readings for most of its
stance, so a resting height taken from those lowest frames would put most of the stance above
the height gate. Speed is taken from positions smoothed over ``smooth_s``.

The fit holds its feet still on these frames, and QC measures sliding on them: the fit's
own feet do not choose the frames its sliding is measured on, but the figure checks that the
fit kept still what it was told was still. Stance the keypoints miss (mostly each contact's
first and last frames) is not in it, so this figure is lower than the sliding on the true
contact frames that the evaluation reports where there is ground truth.
"""

from __future__ import annotations


import numpy as np
from scipy.ndimage import gaussian_filter1d, label, map_coordinates, minimum_filter

from ..body.skeleton import KEYPOINT_INDEX
from ..settings import Stance

# The fit's foot contact points (FOOT_POINTS in QC, FOOT_CONTACT_FROM_KEYPOINTS in the
# body model): left heel, left toe, right heel, right toe; each side's ankle stands in.
CONTACT_KEYPOINTS = tuple(
    KEYPOINT_INDEX[f"{side}_{part}"] for side in ("left", "right") for part in ("heel", "big_toe")
)
ANKLES = tuple(KEYPOINT_INDEX[f"{side}_ankle"] for side in ("left", "right") for _ in range(2))
RESTING_PERCENTILE = 5.0


def ground_for_feet(heightmap: dict) -> dict:
    """The height map with each cell the lowest of its 3 x 3 neighbourhood, cells with no
    surface reading as the floor. Interpolated, it never raises a step's edge under a foot
    beside the step (as interpolating the map itself does, half a cell out), and unlike the
    lowest of the four surrounding cells it is continuous: a fit's steps stall on that
    one's jumps."""
    height = np.where(np.isfinite(heightmap["height"]), heightmap["height"], heightmap["floor_z"])
    return {**heightmap, "height": minimum_filter(height, size=3, mode="nearest")}


def surface_height(ground: dict, xy: np.ndarray) -> np.ndarray:
    """Height of ``ground`` (a height map without NaN) under points (..., 2), bilinear, edges held."""
    height = ground["height"]
    gx = np.clip((xy[..., 0] - float(ground["x"][0])) / float(ground["cell_m"]), 0, height.shape[1] - 1)
    gy = np.clip((xy[..., 1] - float(ground["y"][0])) / float(ground["cell_m"]), 0, height.shape[0] - 1)
    return map_coordinates(height, [gy.ravel(), gx.ravel()], order=1).reshape(gx.shape)


def _hysteresis(enter: np.ndarray, stay: np.ndarray) -> np.ndarray:
    """Every run of ``stay`` (or ``enter``) frames that holds an ``enter`` frame, both ways in
    time: a heel slowing into its strike is as much in contact as a toe speeding up to leave."""
    runs, _ = label(stay | enter)
    return np.isin(runs, np.unique(runs[enter]))


def _drop_short_runs(state: np.ndarray, min_frames: int) -> np.ndarray:
    edges = np.flatnonzero(np.diff(np.r_[0, state.astype(int), 0]))
    out = state.copy()
    for start, stop in zip(edges[::2], edges[1::2]):
        if stop - start < min_frames:
            out[start:stop] = False
    return out


def _resting_clearance(clearance: np.ndarray, slow: np.ndarray) -> np.ndarray:
    """(P,) each point's clearance (T, P) at rest: its median over its ``slow`` frames (T, P),
    most of which are stance, or its RESTING_PERCENTILE where it is never slow."""
    rest = np.percentile(clearance, RESTING_PERCENTILE, axis=0)
    for p in np.flatnonzero(slow.any(0)):
        rest[p] = np.median(clearance[slow[:, p], p])
    return rest


def foot_contact(
    keypoints: np.ndarray,
    fps: float,
    heightmap: dict,
    valid: np.ndarray | None,
    settings: Stance,
) -> np.ndarray:
    """(T, 4) bool contact of left heel, left toe, right heel, right toe from keypoints (T, 23, 3)
    in the KEYPOINTS layout. ``valid`` (T, 23) marks triangulated keypoints; a foot keypoint
    never triangulated (a detector without feet) is replaced by its side's ankle."""
    keypoints = np.asarray(keypoints, float)
    if keypoints.ndim != 3 or keypoints.shape[1:] != (len(KEYPOINT_INDEX), 3):
        raise ValueError(f"keypoints must be (T, {len(KEYPOINT_INDEX)}, 3), got {keypoints.shape}")
    seen = np.ones(keypoints.shape[:2], bool) if valid is None else np.asarray(valid, bool)
    columns = [foot if seen[:, foot].any() else ankle for foot, ankle in zip(CONTACT_KEYPOINTS, ANKLES)]
    points = keypoints[:, columns]
    if len(points) < 2:
        return np.zeros((len(points), len(columns)), bool)
    smooth = gaussian_filter1d(points, max(settings.smooth_s * fps, 1e-3), axis=0, mode="nearest")
    speed = np.linalg.norm(np.gradient(smooth, axis=0), axis=-1) * fps
    clearance = smooth[..., 2] - surface_height(ground_for_feet(heightmap), smooth[..., :2])
    height = clearance - _resting_clearance(clearance, speed < settings.speed_on)
    enter = (speed < settings.speed_on) & (height < settings.height_on)
    stay = (speed < settings.speed_off) & (height < settings.height_off)
    min_frames = max(1, int(round(settings.min_s * fps)))
    return np.stack(
        [_drop_short_runs(_hysteresis(enter[:, p], stay[:, p]), min_frames) for p in range(len(columns))], 1
    )
