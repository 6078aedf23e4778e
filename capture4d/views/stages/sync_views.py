"""Rule sync_views: Cut both views to their common interval from the sheet's v1_start/v2_start;
propose both from the cue's vanishing and the offset at which the registered views' keypoints
agree best."""

from __future__ import annotations

import logging
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...contracts import Keypoints2D
from ...io import (
    InputError,
    atomic_path,
    read_image,
    read_json,
    read_npz,
    write_json,
)
from ...logs import Progress
from ...settings import SyncViews
from .. import VIEWS
from ..sync import common_interval, keypoint_offset, plot_evidence, propose_start, spot_candidates

log = logging.getLogger("capture4d")


@dataclass(frozen=True)
class SyncFiles:
    """Per view (in VIEWS' order): the frames folder, view.json, the 2D keypoints and the registration."""

    frames: list[str]
    views: list[str]
    keypoints: list[str]
    registrations: list[str]


def _cue(files: SyncFiles, window: int, scene: str, sequence: str) -> tuple[dict, dict]:
    """Per view: the cue's proposal and signal over every frame, and the frame count."""
    cue, frames = {}, {}
    for view, folder, meta in zip(VIEWS, files.frames, files.views):
        frames[view] = read_json(meta)["frames"]
        candidates, brightness = [], []
        progress = Progress(f"{scene}/{sequence} {view}: looking for the cue", frames[view], unit="frames")
        for f in range(frames[view]):
            progress(f)
            image = read_image(Path(folder) / f"{f:06d}.jpg", scene, sequence)
            candidates.append(spot_candidates(image))
            brightness.append(image.mean())
        progress.done(frames[view])
        proposal, signal = propose_start(np.stack(candidates), np.array(brightness), window)
        cue[view] = {"proposal": proposal, "signal": signal}
    return cue, frames


def _by_keypoints(files: SyncFiles, s: SyncViews, frames: dict, scene: str, sequence: str) -> dict:
    """The offset at which both registered views' keypoints agree best (views.sync.keypoint_offset)."""
    kp, cams = [], []
    for view, path, fit in zip(VIEWS, files.keypoints, files.registrations):
        kp.append(Keypoints2D.load(path).keypoints)
        cams.append(read_npz(fit, ("c2w", "K")))
        if len(kp[-1]) != frames[view] or len(cams[-1]["c2w"]) != frames[view]:
            raise InputError(
                f"{path}, {fit} (scene {scene!r}, sequence {sequence!r}): {len(kp[-1])} keypoint "
                f"and {len(cams[-1]['c2w'])} camera frames, {view} has {frames[view]}"
            )
    return keypoint_offset(
        kp[0], kp[1], cams[0]["K"], cams[0]["c2w"], cams[1]["K"], cams[1]["c2w"], s.min_overlap, s.truncate_px
    )


def _check_sheet(
    sheet: dict,
    frames: dict,
    proposals: dict,
    by_keypoints: dict,
    s: SyncViews,
    where: str,
    evidence: str,
    both: str,
) -> None:
    """Refuse a start that is not annotated or past a view's end; warn where the sheet and a
    proposal disagree (``both``: the proposals in words; ``evidence``: the plot to check)."""
    missing = [view for view in VIEWS if sheet[view] is None]
    if missing:
        raise InputError(f"{where}, field {missing[0] + '_start'!r}): not annotated yet; {both} (evidence: {evidence})")
    for view in VIEWS:
        if sheet[view] >= frames[view]:
            raise InputError(
                f"{where}, field '{view}_start'): {sheet[view]} is past the end of {view}, "
                f"which has {frames[view]} frames"
            )
        if abs(sheet[view] - proposals[view]["start"]) > s.max_disagreement_frames:
            log.warning(
                "%s, field '%s_start'): the sheet says %d but the cue vanishes at %d; check %s",
                *(where, view, sheet[view], proposals[view]["start"], evidence),
            )
    sheet_offset = sheet["v2"] - sheet["v1"]
    if abs(sheet_offset - by_keypoints["offset"]) > s.max_disagreement_frames:
        log.warning(
            "%s): the sheet's v2_start - v1_start is %+d but the keypoints agree best at %+.2f; check %s",
            *(where, sheet_offset, by_keypoints["offset"], evidence),
        )


def sync_views(
    files: SyncFiles,
    starts: dict,
    settings: SyncViews,
    outputs: tuple[str | Path, str | Path, str | Path],
    names: tuple[str, str, str],
) -> None:
    """Both views cut to their common interval from the sheet's ``starts`` ({"v1_start",
    "v2_start"}), checked against two independent proposals: the cue's vanishing
    (``sync.propose_start``) and the offset at which the registered views' keypoints agree best
    (``sync.keypoint_offset``). Writes sync.json and its evidence plot.
    ``outputs``: sync.json, the plot, and the evidence (a log file: Snakemake keeps it when this job
    fails and deletes outputs); ``names``: (the sheet, scene, sequence), named in messages."""
    sync_out, plot_out, evidence = outputs
    sheet_path, scene, sequence = names
    sheet = {view: starts[f"{view}_start"] for view in VIEWS}
    cue, frames = _cue(files, settings.window, scene, sequence)
    by_keypoints = _by_keypoints(files, settings, frames, scene, sequence)
    plot_evidence(evidence, cue, by_keypoints, sheet)
    with atomic_path(plot_out) as tmp:
        shutil.copyfile(evidence, tmp)
    proposals = {view: cue[view]["proposal"] for view in VIEWS}
    cue_offset = proposals["v2"]["start"] - proposals["v1"]["start"]
    agreement = cue_offset - by_keypoints["offset"]
    agree = abs(agreement) <= settings.max_estimate_gap_frames
    both = (
        f"the cue vanishes at v1 {proposals['v1']['start']}, v2 {proposals['v2']['start']} (v2 - v1 = "
        f"{cue_offset:+d}); the keypoints agree best at v2 - v1 = {by_keypoints['offset']:+.2f} "
        f"(confidence {by_keypoints['confidence']:.2f})"
    )
    where = f"{sheet_path} (scene {scene!r}, sequence {sequence!r}"
    if not agree:
        log.warning(
            "%s): the two sync estimates disagree by %.1f frames: %s; check %s", where, agreement, both, evidence
        )
    _check_sheet(sheet, frames, proposals, by_keypoints, settings, where, str(evidence), both)
    count = common_interval(sheet, frames)
    log.info(
        "%s/%s: %d synchronised frames from v1 %d and v2 %d; %s", scene, sequence, count, sheet["v1"], sheet["v2"], both
    )
    confidence = min(by_keypoints["confidence"], *(proposals[v]["confidence"] for v in VIEWS)) if agree else 0.0
    write_json(
        sync_out,
        {
            "frames": count,
            "start": sheet,
            "fps": read_json(files.views[0])["fps"],
            "proposal": proposals,  # the cue's, per view
            "keypoints": {k: by_keypoints[k] for k in ("offset", "cost_px", "second_cost_px", "confidence")},
            "cue_offset": cue_offset,
            "agreement_frames": agreement,
            "estimates_agree": agree,
            "confidence": confidence,
            "disagreement_frames": {v: sheet[v] - proposals[v]["start"] for v in VIEWS},
            "sheet_vs_keypoints_frames": sheet["v2"] - sheet["v1"] - by_keypoints["offset"],
            "evidence": evidence,
        },
    )
