"""QC figures: each function draws one figure from arrays and saves it as a PNG.

Figures are drawn with matplotlib's object interface (no pyplot state, no display needed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..io import atomic_path

DPI = 100
ERROR_CLIP_PX = 20.0  # reprojection heat maps saturate here


def _save(fig: Figure, path: str | Path) -> None:
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI)


def registration(
    path,
    views: list[str],
    registered_ratio: np.ndarray,
    residuals_px: dict[str, np.ndarray],
    min_ratio: float,
    max_px: float,
) -> None:
    """Registered fraction per view, and per view the median residual (px) of each kind in ``residuals_px``."""
    fig = Figure(figsize=(9, 3.2))
    ratio_ax, residual_ax = fig.subplots(1, 2)
    ratio_ax.bar(views, registered_ratio, color="tab:blue")
    ratio_ax.axhline(min_ratio, color="tab:red", ls="--", label=f"minimum {min_ratio:.0%}")
    ratio_ax.set(ylim=(0, 1.05), ylabel="registered / sampled frames", title="registered frames")
    ratio_ax.legend(fontsize=8, loc="lower right")
    width = 0.8 / len(residuals_px)
    for i, (label, values) in enumerate(residuals_px.items()):
        residual_ax.bar(np.arange(len(views)) + (i - (len(residuals_px) - 1) / 2) * width, values, width, label=label)
    residual_ax.axhline(max_px, color="tab:red", ls="--", label=f"maximum {max_px:g} px")
    residual_ax.set_xticks(np.arange(len(views)), views)
    residual_ax.set(ylabel="median reprojection (px)", title="registration residuals")
    residual_ax.legend(fontsize=8)
    _save(fig, path)


def keypoints(
    path,
    views: list[str],
    joint_names: list[str],
    fps: float,
    confidence: np.ndarray,
    fitted_px: np.ndarray,
    triangulated_px: np.ndarray,
    min_conf: float,
    max_px: float,
) -> None:
    """Per view (rows): confidence (T, J) and fitted-body error (T, J) as heat maps over time, and the
    per-frame median error of fitted and triangulated joints over keypoints at least ``min_conf`` confident."""
    fig = Figure(figsize=(14, 3.2 * len(views)))
    axes = fig.subplots(len(views), 3, squeeze=False)
    duration = confidence.shape[1] / fps
    extent = (0, duration, len(joint_names) - 0.5, -0.5)
    seconds = np.arange(confidence.shape[1]) / fps
    for row, view in enumerate(views):
        conf_ax, error_ax, median_ax = axes[row]
        image = conf_ax.imshow(
            confidence[row].T, aspect="auto", extent=extent, vmin=0, vmax=1, cmap="viridis", interpolation="nearest"
        )
        fig.colorbar(image, ax=conf_ax, label="confidence")
        trusted = confidence[row] >= min_conf
        image = error_ax.imshow(
            np.where(trusted, fitted_px[row], np.nan).T,
            aspect="auto",
            extent=extent,
            vmin=0,
            vmax=ERROR_CLIP_PX,
            cmap="magma",
            interpolation="nearest",
        )
        fig.colorbar(image, ax=error_ax, label="px")
        for ax, title in ((conf_ax, "2D confidence"), (error_ax, "fitted body reprojection error")):
            ax.set_yticks(range(len(joint_names)), joint_names, fontsize=6)
            ax.set(title=f"{view}: {title}", xlabel="time (s)")
        for errors, label in ((fitted_px[row], "fitted body"), (triangulated_px[row], "triangulated")):
            median_ax.plot(seconds, np.nanmedian(np.where(trusted, errors, np.nan), axis=1), lw=0.8, label=label)
        median_ax.axhline(max_px, color="tab:red", ls="--", label=f"maximum {max_px:g} px")
        median_ax.set(title=f"{view}: median over confident joints", xlabel="time (s)", ylabel="px", ylim=(0, None))
        median_ax.legend(fontsize=8, loc="upper right")
    _save(fig, path)


def fit_losses(
    path, stages: list[str], start: np.ndarray, end: np.ndarray, terms: list[str], term_values: np.ndarray
) -> None:
    """Total loss at the start and end of each fit stage (log scale), and the final weighted terms."""
    fig = Figure(figsize=(10, 3.4))
    stage_ax, term_ax = fig.subplots(1, 2)
    x = np.arange(len(stages))
    stage_ax.bar(x - 0.2, start, 0.4, label="start")
    stage_ax.bar(x + 0.2, end, 0.4, label="end")
    stage_ax.set_xticks(x, stages)
    stage_ax.set_yscale("log")
    stage_ax.set(title="loss per stage", ylabel="loss")
    stage_ax.legend(fontsize=8)
    term_ax.barh(terms, term_values, color="tab:green")
    term_ax.invert_yaxis()
    term_ax.set(title="final weighted terms", xlabel="loss")
    _save(fig, path)


def feet(path, point_names: list[str], fps: float, contact: np.ndarray, sliding_mm: np.ndarray, max_mm: float) -> None:
    """Contact (T, P) per foot point over time, and each point's sliding (T-1, P) in mm per frame."""
    fig = Figure(figsize=(11, 5))
    contact_ax, sliding_ax = fig.subplots(2, 1, sharex=True)
    duration = len(contact) / fps
    contact_ax.imshow(
        contact.T,
        aspect="auto",
        cmap="Greys",
        vmin=0,
        vmax=1,
        interpolation="nearest",
        extent=(0, duration, len(point_names) - 0.5, -0.5),
    )
    contact_ax.set_yticks(range(len(point_names)), point_names)
    contact_ax.set_title("foot contact from the 3D keypoints (dark = in contact)")
    seconds = np.arange(1, len(contact)) / fps
    for i, name in enumerate(point_names):
        sliding_ax.plot(seconds, sliding_mm[:, i], ".", ms=2, label=name)
    sliding_ax.axhline(max_mm, color="tab:red", ls="--", label=f"maximum mean {max_mm:g} mm")
    sliding_ax.set(
        title="sliding of the fitted feet while in contact", xlabel="time (s)", ylabel="mm per frame", ylim=(0, None)
    )
    sliding_ax.legend(fontsize=8, ncol=5, loc="upper right")
    _save(fig, path)


def top_view(
    path,
    height: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    cell_m: float,
    cameras: dict[str, np.ndarray],
    pelvis: np.ndarray,
    markers: dict[str, np.ndarray],
) -> None:
    """Height map (ny, nx) over cell centres x, y; camera paths and the pelvis path (T, 2); markers (x, y)."""
    fig = Figure(figsize=(8, 7))
    ax = fig.subplots()
    half = cell_m / 2
    image = ax.imshow(
        height,
        origin="lower",
        cmap="Greys",
        interpolation="nearest",
        extent=(x[0] - half, x[-1] + half, y[0] - half, y[-1] + half),
    )
    fig.colorbar(image, ax=ax, label="surface height (m)", shrink=0.8)
    for view, path_xy in cameras.items():
        ax.plot(*path_xy.T, lw=1.2, label=f"camera {view}")
        ax.plot(*path_xy[0], "o", color=ax.lines[-1].get_color(), ms=5)
    ax.plot(*pelvis.T, lw=1.5, color="tab:red", label="pelvis")
    ax.plot(*pelvis[0], "o", color="tab:red", ms=5)
    for name, xy in markers.items():
        ax.plot(*xy, "*", color="gold", mec="black", ms=14)
        ax.annotate(f"marker {name}", tuple(xy), xytext=(6, 6), textcoords="offset points", fontsize=8)
    ax.set(xlabel="x (m)", ylabel="y (m)", title="top view (dots: start)", aspect="equal")
    ax.legend(fontsize=8, loc="upper right")
    _save(fig, path)


def histograms(path, panels: dict[str, np.ndarray]) -> None:
    """One histogram per panel (quantity with unit -> values), two by two, lettered a, b, c, ..."""
    fig = Figure(figsize=(10, 7))
    axes = fig.subplots(2, (len(panels) + 1) // 2, squeeze=False).ravel()
    for ax, letter, (quantity, values) in zip(axes, "abcdefgh", panels.items()):
        ax.hist(values, bins=max(5, min(20, len(values))), color="tab:blue", edgecolor="white")
        ax.set(title=f"({letter})", xlabel=quantity, ylabel="count")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    _save(fig, path)
