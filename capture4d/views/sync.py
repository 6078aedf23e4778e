"""Synchronising the two views on the sync cue: a small bright spot (a laser pointer's)
or a flash that is visible in both views until one instant, when it vanishes.

Per frame the cue's strength is measured twice: the brightest small spot (a white
top-hat, bright against its neighbourhood) and the global brightness. The proposed
start index is the frame after the sharpest lasting drop of the spot score (or of the
brightness, when no spot is found), so annotation becomes a check, not a search.
"""
from __future__ import annotations

import cv2
import numpy as np

SPOT_KERNEL_PX = 9  # a spot smaller than this is a spot; larger bright regions are scenery


def cue_scores(frame: np.ndarray) -> tuple[float, float]:
    """(spot strength, mean brightness) of one RGB frame."""
    gray = frame.min(axis=2)  # a white spot is bright in every channel; coloured texture is not
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (SPOT_KERNEL_PX, SPOT_KERNEL_PX))
    tophat = cv2.morphologyEx(gray, cv2.MORPH_TOPHAT, kernel)
    return float(tophat.max()), float(frame.mean())


def propose_start(spot: np.ndarray, brightness: np.ndarray, window: int = 5) -> dict:
    """The first frame without the cue: the largest drop between the `window` frames
    before and after a frame, in the spot score (or the brightness)."""
    def best_drop(signal):
        n = len(signal)
        drops = np.full(n, -np.inf)
        for k in range(1, n):
            before = signal[max(0, k - window):k]
            after = signal[k:k + window]
            drops[k] = np.min(before) - np.max(after)  # lasting: every frame before above every frame after
        k = int(np.argmax(drops))
        return k, float(drops[k])

    spot_k, spot_drop = best_drop(np.asarray(spot, float))
    flash_k, flash_drop = best_drop(np.asarray(brightness, float))
    spot_range = float(np.ptp(spot)) or 1.0
    flash_range = float(np.ptp(brightness)) or 1.0
    if spot_drop / spot_range >= flash_drop / flash_range:
        return {"start": spot_k, "cue": "spot", "drop": spot_drop, "confidence": spot_drop / spot_range}
    return {"start": flash_k, "cue": "flash", "drop": flash_drop, "confidence": flash_drop / flash_range}


def common_interval(starts: dict[str, int], frames: dict[str, int]) -> int:
    """Number of synchronised frames: both views from their start to the first one's end."""
    return min(frames[v] - starts[v] for v in starts)


def plot_evidence(path, scores: dict[str, np.ndarray], proposals: dict[str, dict], sheet: dict[str, int | None]) -> None:
    """One panel per view: the cue's strength over frames, the proposal and the sheet's index."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import atomic_path

    fig, axes = plt.subplots(len(scores), 1, figsize=(9, 2.6 * len(scores)), squeeze=False)
    for ax, (view, score) in zip(axes[:, 0], scores.items()):
        proposal = proposals[view]
        signal = score[:, 0] if proposal["cue"] == "spot" else score[:, 1]
        ax.plot(signal, lw=1, color="0.3", label=f"{proposal['cue']} strength")
        ax.axvline(proposal["start"], color="tab:blue", ls="--", label=f"proposed start {proposal['start']}")
        if sheet[view] is not None:
            ax.axvline(sheet[view], color="tab:red", ls=":", label=f"sheet start {sheet[view]}")
        ax.set_xlim(0, min(len(signal), proposal["start"] + 150))
        ax.set_title(f"{view}: the cue should drop at the start frame and stay low", fontsize=9)
        ax.set_xlabel("frame")
        ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
