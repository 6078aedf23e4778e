"""Synchronising the two views, with two independent estimates.

1. The sync cue: a laser pointer's dot (a few pixels, saturated white core, red halo)
   visible in both views until one instant, when it vanishes and stays gone; or a flash.
   Per frame the strongest dot-like spots are found (a small bright top-hat in every
   channel with red light around it); spots are linked over frames into tracks (the dot
   wanders with the hand, and the performer may hide it for a while); the cue is the
   strongest persistent track, and the start index is the frame after its last sighting.
2. The performer: once each phone is registered in the scene (which needs no sync), the
   offset at which both views' 2D keypoints agree best with the two cameras' epipolar
   geometry, refined below a frame. It gives the views' relative offset only.

Pose2Sim's keypoint-speed correlation is here too, as the weaker baseline of bench/sync.py.
"""

from __future__ import annotations

import warnings

import cv2
import numpy as np

SPOT_KERNEL_PX = 5  # a core smaller than this is a dot; larger bright regions (a printed square) are scenery
HALO_PX = 2  # the red halo's distance from the core's centre
SPOTS_PER_FRAME = 5
LINK_PX = 8  # a dot moves less than this between sightings (plus half a pixel per frame of a gap)
MAX_GAP = 30  # frames the performer may hide the dot for
SIGHTED = 0.7  # a sighting of the cue scores at least this fraction of its track's typical score


def _shift(image: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """``image`` moved so that out[y, x] = image[y + dy, x + dx] (edges repeated)."""
    return cv2.warpAffine(
        image,
        np.array([[1, 0, -dx], [0, 1, -dy]], np.float32),
        image.shape[::-1],
        flags=cv2.INTER_NEAREST,
        borderMode=cv2.BORDER_REPLICATE,
    )


def spot_candidates(frame: np.ndarray, count: int = SPOTS_PER_FRAME) -> np.ndarray:
    """The ``count`` strongest laser-dot-like spots of one RGB frame: (count, 3) rows of
    (x, y, score), score 0 where there are fewer. The score is the geometric mean of
    - the core's white: its darkest channel (a laser's core is near saturation in all three),
    - the core's contrast: a top-hat of the darkest channel (a spot smaller than
      SPOT_KERNEL_PX; coloured texture and large bright regions are not),
    - its red: red above green and blue at the spot (JPEG's halved colour resolution
      spreads the halo's red over the core), and
    - the halo around it: that red HALO_PX away on all four sides, the weakest side
      counting, so that a white edge beside a red object does not pass.
    Skin, a white print beside a red shoe or a bright speck of texture each pass some of
    these, a laser dot all four (checked on the demo's frames: tests/test_sync.py)."""
    r, g, b = (frame[..., c].astype(np.float32) for c in range(3))
    darkest = np.minimum(np.minimum(r, g), b)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (SPOT_KERNEL_PX, SPOT_KERNEL_PX))
    near = np.ones((3, 3), np.uint8)  # the core's pixel and the red's may be one pixel apart
    white = darkest
    core = cv2.morphologyEx(darkest, cv2.MORPH_TOPHAT, kernel)
    redness = np.clip(cv2.GaussianBlur(r - np.maximum(g, b), (0, 0), 1.0), 0, None)
    halo = _shift(redness, -HALO_PX, 0)
    for dy, dx in ((HALO_PX, 0), (0, -HALO_PX), (0, HALO_PX)):
        halo = np.minimum(halo, _shift(redness, dy, dx))
    score = np.sqrt(np.sqrt(white * core * cv2.dilate(redness, near) * halo))
    peaks = (score >= cv2.dilate(score, kernel)) & (score > 0)
    ys, xs = np.nonzero(peaks)
    order = np.argsort(score[ys, xs])[::-1][:count]
    out = np.zeros((count, 3))
    out[: len(order)] = np.stack([xs[order], ys[order], score[ys[order], xs[order]]], 1)
    return out


def cue_track(candidates: np.ndarray, window: int) -> dict:
    """The cue's track through per-frame spots (T, k, 3): spots linked frame to frame
    (within LINK_PX, plus half a pixel per frame of a gap, across up to MAX_GAP hidden frames);
    of the tracks seen in at least ``window`` frames, the one of the highest typical
    score wins (the median of its stronger half). Returns its per-frame score (0 where
    unseen), its sighted frames (at least SIGHTED of the typical score) and that score."""
    n = len(candidates)
    tracks: list[dict] = []
    active: list[dict] = []
    for f in range(n):
        active = [t for t in active if f - t["last"] <= MAX_GAP]
        extended = []
        for x, y, s in candidates[f]:
            if s <= 0:
                continue
            near = [
                (np.hypot(x - t["x"], y - t["y"]), i)
                for i, t in enumerate(active)
                if i not in extended and np.hypot(x - t["x"], y - t["y"]) <= LINK_PX + 0.5 * (f - t["last"] - 1)
            ]
            if near:
                i = min(near)[1]
                track = active[i]
                extended.append(i)
            else:
                track = {"frames": [], "scores": []}
                tracks.append(track)
                active.append(track)
                extended.append(len(active) - 1)
            track.update(x=x, y=y, last=f)
            track["frames"].append(f)
            track["scores"].append(s)
    score = np.zeros(n)
    lasting = [t for t in tracks if len(t["frames"]) >= window]
    if not lasting:
        return {"score": score, "frames": np.zeros(0, int), "level": 0.0}
    for t in lasting:
        t["level"] = float(np.median(np.sort(t["scores"])[len(t["scores"]) // 2 :]))
    best = max(lasting, key=lambda t: t["level"])
    frames, scores = np.array(best["frames"]), np.array(best["scores"])
    score[frames] = scores
    return {"score": score, "frames": frames[scores >= SIGHTED * best["level"]], "level": best["level"]}


def propose_start(candidates: np.ndarray, brightness: np.ndarray, window: int) -> tuple[dict, np.ndarray]:
    """The first frame without the cue. A laser dot: the frame after the cue track's last
    sighting, when it was sighted in at least ``window`` frames. Otherwise a flash: the
    largest lasting drop of the brightness (every frame of ``window`` before above every
    one after). ``confidence`` in [0, 1]: how far the cue stands above what the frames
    show where it is not (the best spot elsewhere, or the brightness' spread). Returns the
    proposal and the cue's strength per frame (the track's score, or the brightness)."""
    track = cue_track(candidates, window)
    n = len(candidates)
    if len(track["frames"]) >= window:
        start = int(track["frames"].max()) + 1
        sighted = np.zeros(n, bool)
        sighted[track["frames"]] = True
        # The strongest spot of the frames after the cue vanished, anywhere: texture, highlights.
        background = float(np.percentile(candidates[start:, 0, 2], 95)) if start < n else 0.0
        return {
            "start": start,
            "cue": "spot",
            "sighted_frames": int(sighted.sum()),
            "hidden_frames": int(start - track["frames"].min() - sighted.sum()),
            "level": track["level"],
            "background": background,
            "confidence": float(np.clip(1 - background / track["level"], 0, 1)),
        }, track["score"]
    signal = np.asarray(brightness, float)
    drops = np.full(n, -np.inf)
    for k in range(1, n):
        drops[k] = np.min(signal[max(0, k - window) : k]) - np.max(signal[k : k + window])
    k = int(np.argmax(drops))
    return {
        "start": k,
        "cue": "flash",
        "drop": float(drops[k]),
        "confidence": float(np.clip(drops[k] / (np.ptp(signal) or 1.0), 0, 1)),
    }, signal


def _fundamental(K1: np.ndarray, c2w1: np.ndarray, K2: np.ndarray, c2w2: np.ndarray) -> np.ndarray:
    """Fundamental matrices (n, 3, 3) with x2^T F x1 = 0, from camera-to-world poses (n, 4, 4)."""
    R = np.einsum("nji,njk->nik", c2w2[:, :3, :3], c2w1[:, :3, :3])  # camera 1 -> camera 2
    t = np.einsum("nji,nj->ni", c2w2[:, :3, :3], c2w1[:, :3, 3] - c2w2[:, :3, 3])
    tx = np.zeros((len(t), 3, 3))
    tx[:, 0, 1], tx[:, 0, 2], tx[:, 1, 2] = -t[:, 2], t[:, 1], -t[:, 0]
    tx -= tx.transpose(0, 2, 1)
    return np.linalg.inv(K2).T @ (tx @ R) @ np.linalg.inv(K1)


def epipolar_px(keypoints1: np.ndarray, keypoints2: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Signed Sampson distance in pixels (n, J) of matched keypoints (n, J, >=2) under F (n, 3, 3)."""
    x1 = np.concatenate([keypoints1[..., :2], np.ones(keypoints1.shape[:2] + (1,))], -1)
    x2 = np.concatenate([keypoints2[..., :2], np.ones(keypoints2.shape[:2] + (1,))], -1)
    Fx1 = np.einsum("nij,nkj->nki", F, x1)
    Ftx2 = np.einsum("nji,nkj->nki", F, x2)
    num = np.einsum("nki,nki->nk", x2, Fx1)
    den = Fx1[..., 0] ** 2 + Fx1[..., 1] ** 2 + Ftx2[..., 0] ** 2 + Ftx2[..., 1] ** 2
    return num / np.sqrt(np.maximum(den, 1e-12))


def _less_joint_median(error: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """``error`` (n, J) less each joint's median over the n frames, weighted by ``weight`` (n, J)."""
    order = np.argsort(error, axis=0)
    cumulative = np.cumsum(np.take_along_axis(weight, order, 0), axis=0)
    # The first sorted entry that reaches half the weight (an unweighted one never does).
    middle = np.argmax(cumulative >= 0.5 * cumulative[-1], axis=0)
    median = np.take_along_axis(np.take_along_axis(error, order, 0), middle[None], 0)[0]
    return error - np.where(cumulative[-1] > 0, median, 0.0)


def _offsets(n1: int, n2: int, min_overlap: float) -> np.ndarray:
    """Candidate offsets d (view 2's frame f + d is view 1's frame f) whose overlap is at
    least ``min_overlap`` of the shorter view."""
    need = max(int(np.ceil(min_overlap * min(n1, n2))), 2)
    if need > min(n1, n2):
        raise ValueError(f"views of {n1} and {n2} frames are too short to compare")
    return np.arange(need - n1, n2 - need + 1)


def _pairs(d: int, n1: int, n2: int) -> np.ndarray:
    return np.arange(max(0, -d), min(n1, n2 - d))


def _image_speed(keypoints: np.ndarray) -> np.ndarray:
    """Per frame and joint (T, J): pixels moved to the previous or next frame, the larger."""
    seen = (keypoints[1:, :, 2] > 0) & (keypoints[:-1, :, 2] > 0)
    step = np.where(seen, np.linalg.norm(np.diff(keypoints[..., :2], axis=0), axis=-1), 0.0)
    speed = np.zeros(keypoints.shape[:2])
    speed[1:] = step
    speed[:-1] = np.maximum(speed[:-1], step)
    return speed


def keypoint_offset(
    keypoints1: np.ndarray,
    keypoints2: np.ndarray,
    K1: np.ndarray,
    c2w1: np.ndarray,
    K2: np.ndarray,
    c2w2: np.ndarray,
    min_overlap: float,
    truncate_px: float,
) -> dict:
    """The offset d (frames, below a frame) at which view 2's frame f + d and view 1's frame f
    show the same instant, from the performer's keypoints (T, J, 3) per raw frame of each view
    and each view's camera-to-world per raw frame: the mean epipolar (signed Sampson) distance,
    less each joint's weighted median over the compared frames, truncated at ``truncate_px``,
    weighted by confidence and by how fast the joint moves in the images (up to
    ``truncate_px`` per frame), is smallest there. The minimum is refined
    by a parabola through its neighbours. ``confidence`` in [0, 1]: 1 - the minimum's cost over
    the next best local minimum's."""
    n1, n2 = len(keypoints1), len(keypoints2)
    offsets = _offsets(n1, n2, min_overlap)
    speed1, speed2 = _image_speed(keypoints1), _image_speed(keypoints2)
    cost = np.full(len(offsets), np.nan)
    for k, d in enumerate(offsets):
        f1 = _pairs(d, n1, n2)
        a, b = keypoints1[f1], keypoints2[f1 + d]
        # A joint standing still agrees at every offset: only moving joints tell the time.
        weight = a[..., 2] * b[..., 2] * np.minimum(speed1[f1] + speed2[f1 + d], truncate_px)
        if weight.sum() <= 0:
            continue
        # Each joint's constant epipolar offset (the calibration's error, or a landmark the
        # detector places differently from the two sides) is no evidence of time: a wrong
        # offset can only partly cancel it, which biased real pairs by 2-3 frames.
        error = _less_joint_median(epipolar_px(a, b, _fundamental(K1, c2w1[f1], K2, c2w2[f1 + d])), weight)
        error = np.minimum(np.abs(error), truncate_px)
        cost[k] = float((weight * error).sum() / weight.sum())
    if np.isnan(cost).all():
        raise ValueError("no frame where both views see a keypoint, at any offset")
    best = int(np.nanargmin(cost))
    offset = float(offsets[best])
    if 0 < best < len(cost) - 1 and np.isfinite(cost[best - 1 : best + 2]).all():
        left, mid, right = cost[best - 1 : best + 2]
        curvature = left - 2 * mid + right
        if curvature > 0:
            offset += float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5))
    # Ambiguity: the next best local minimum (lowest within 5 frames either side, a gait
    # cycle away for instance), or the worst offset when the minimum is the only one.
    filled = np.where(np.isnan(cost), np.inf, cost)
    lowest_near = np.array([filled[max(0, k - 5) : k + 6].min() for k in range(len(cost))])
    others = (filled == lowest_near) & (np.abs(offsets - offsets[best]) > 5) & np.isfinite(filled)
    second = float(filled[others].min()) if others.any() else float(np.nanmax(cost))
    return {
        "offset": offset,
        "cost_px": float(cost[best]),
        "second_cost_px": second,
        "confidence": float(np.clip(1 - cost[best] / second, 0, 1)) if second > 0 else 0.0,
        "offsets": offsets,
        "cost": cost,
    }


def speed_offset(
    keypoints1: np.ndarray, keypoints2: np.ndarray, min_overlap: float, smooth_frames: float = 2.0
) -> dict:
    """Pose2Sim's baseline: the offset d that best correlates the two views' keypoint speeds
    (per frame, the median image speed of the joints seen in consecutive frames, low-passed
    by a Gaussian of ``smooth_frames``). It assumes still cameras and ignores geometry."""
    from scipy.ndimage import gaussian_filter1d

    def speed(kp):
        seen = (kp[1:, :, 2] > 0) & (kp[:-1, :, 2] > 0)
        step = np.where(seen, np.linalg.norm(np.diff(kp[..., :2], axis=0), axis=-1), np.nan)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # frames where no joint is seen twice
            s = np.nanmedian(step, axis=1)
        known = np.isfinite(s)
        s = np.interp(np.arange(len(s)), np.flatnonzero(known), s[known])
        return np.r_[s[0], gaussian_filter1d(s, smooth_frames)]

    s1, s2 = speed(keypoints1), speed(keypoints2)
    offsets = _offsets(len(s1), len(s2), min_overlap)
    corr = np.full(len(offsets), -np.inf)
    for k, d in enumerate(offsets):
        f1 = _pairs(d, len(s1), len(s2))
        a, b = s1[f1], s2[f1 + d]
        if a.std() > 0 and b.std() > 0:
            corr[k] = float(np.corrcoef(a, b)[0, 1])
    best = int(np.argmax(corr))
    return {"offset": float(offsets[best]), "correlation": float(corr[best])}


def common_interval(starts: dict[str, int], frames: dict[str, int]) -> int:
    """Number of synchronised frames: both views from their start to the first one's end."""
    return min(frames[v] - starts[v] for v in starts)


def plot_evidence(path, cue: dict[str, dict], keypoints: dict | None, sheet: dict[str, int | None]) -> None:
    """One panel per view: the cue's strength over frames, its proposal and the sheet's
    index; one panel with the keypoints' cost over the offset and both estimates of it.
    ``cue`` per view: {"proposal", "signal"}; ``keypoints``: keypoint_offset's result."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import atomic_path

    rows = len(cue) + (keypoints is not None)
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.6 * rows), squeeze=False)
    for ax, (view, item) in zip(axes[:, 0], cue.items()):
        proposal, signal = item["proposal"], item["signal"]
        ax.plot(signal, lw=1, color="0.3", label=f"{proposal['cue']} strength")
        ax.axvline(proposal["start"], color="tab:blue", ls="--", label=f"cue vanishes: start {proposal['start']}")
        if sheet[view] is not None:
            ax.axvline(sheet[view], color="tab:red", ls=":", label=f"sheet start {sheet[view]}")
        ax.set_xlim(0, min(len(signal), proposal["start"] + 150))
        ax.set_title(f"{view}: the cue is seen until the start frame, then never again", fontsize=9)
        ax.set_xlabel("frame")
        ax.legend(fontsize=8, loc="upper right")
    if keypoints is not None:
        ax = axes[-1, 0]
        ax.plot(keypoints["offsets"], keypoints["cost"], lw=1, color="0.3", label="keypoints' epipolar distance")
        ax.axvline(keypoints["offset"], color="tab:blue", ls="--", label=f"keypoints: {keypoints['offset']:+.2f}")
        views = list(cue)
        by_cue = cue[views[1]]["proposal"]["start"] - cue[views[0]]["proposal"]["start"]
        ax.axvline(by_cue, color="tab:green", ls=":", label=f"cue: {by_cue:+d}")
        first, second = sheet[views[0]], sheet[views[1]]
        if first is not None and second is not None:
            ax.axvline(second - first, color="tab:red", ls="-.", lw=0.8, label=f"sheet: {second - first:+d}")
        ax.set_xlabel(f"offset: {views[1]} start - {views[0]} start (frames)")
        ax.set_ylabel("px")
        ax.set_title(
            "two-view agreement of the performer's keypoints over the offset: lowest at the true one", fontsize=9
        )
        ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
