"""The numbers behind the QC figures, and pass/warn checks against thresholds."""

from __future__ import annotations

import numpy as np


FOOT_POINTS = ("left heel", "left toe", "right heel", "right toe")  # the fit's foot points, in order
PATH_SAMPLE_S = 0.2  # trajectories are measured between positions this far apart, so jitter adds no length
FLOOR_TOLERANCE_M = 0.05  # a height-map cell within this of the floor level is floor


def path_length_m(positions: np.ndarray, fps: float, sample_s: float = PATH_SAMPLE_S) -> float:
    """Length of the path through positions (T, D) sampled every ``sample_s`` seconds (and the last one)."""
    step = max(1, round(sample_s * fps))
    samples = positions[np.unique(np.r_[np.arange(0, len(positions), step), len(positions) - 1])]
    return float(np.linalg.norm(np.diff(samples, axis=0), axis=-1).sum())


def floor_area_m2(height: np.ndarray, cell_m: float, floor_z: float, tolerance_m: float = FLOOR_TOLERANCE_M) -> float:
    """Area of the height map's cells whose top surface is the floor (NaN cells have no surface)."""
    with np.errstate(invalid="ignore"):
        floor = np.abs(height - floor_z) <= tolerance_m
    return float(floor.sum() * cell_m**2)


def foot_sliding_mm(feet: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """Displacement (T-1, P) in mm of each foot point (T, P, 3) from frame to frame; NaN unless in contact on both."""
    step = np.linalg.norm(np.diff(feet, axis=0), axis=-1) * 1000
    return np.where(contact[1:] & contact[:-1], step, np.nan)


def check(value: float | None, threshold: float, at_most: bool) -> dict:
    """A pass/warn flag: ``value`` must be at most (or at least) ``threshold``; no value (None) warns."""
    passed = value is not None and (value <= threshold if at_most else value >= threshold)
    return {
        "value": value,
        "threshold": threshold,
        "rule": "at_most" if at_most else "at_least",
        "flag": "pass" if passed else "warn",
    }
