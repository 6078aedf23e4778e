"""Rule sync_views: the common interval of both views; two independent proposals for the start indices."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
import shutil
from pathlib import Path

import numpy as np

from capture4d.io import InputError, atomic_path, read_image, read_json, read_npz, write_json
from capture4d.logs import run_stage
from capture4d.views import VIEWS
from capture4d.views.sync import common_interval, keypoint_offset, plot_evidence, propose_start, spot_candidates


def _cue(w, window: int) -> tuple[dict, dict]:
    """Per view: the cue's proposal and signal over every frame, and the frame count."""
    cue, frames = {}, {}
    for view, folder, meta in zip(VIEWS, snakemake.input.frames, snakemake.input.views):
        frames[view] = read_json(meta)["frames"]
        candidates, brightness = [], []
        for f in range(frames[view]):
            image = read_image(Path(folder) / f"{f:06d}.jpg", w.scene, w.sequence)
            candidates.append(spot_candidates(image))
            brightness.append(image.mean())
        proposal, signal = propose_start(np.stack(candidates), np.array(brightness), window)
        cue[view] = {"proposal": proposal, "signal": signal}
    return cue, frames


def _by_keypoints(w, p, frames: dict) -> dict:
    """The offset at which both registered views' keypoints agree best (views.sync.keypoint_offset)."""
    kp, cams = [], []
    for view, path, fit in zip(VIEWS, snakemake.input.keypoints, snakemake.input.registrations):
        kp.append(read_npz(path, ("keypoints",))["keypoints"])
        cams.append(read_npz(fit, ("c2w", "K")))
        if len(kp[-1]) != frames[view] or len(cams[-1]["c2w"]) != frames[view]:
            raise InputError(
                f"{path}, {fit} (scene {w.scene!r}, sequence {w.sequence!r}): {len(kp[-1])} keypoint "
                f"and {len(cams[-1]['c2w'])} camera frames, {view} has {frames[view]}"
            )
    return keypoint_offset(
        kp[0], kp[1], cams[0]["K"], cams[0]["c2w"], cams[1]["K"], cams[1]["c2w"], p.min_overlap, p.truncate_px
    )


def main():
    w, p = snakemake.wildcards, snakemake.params
    log = logging.getLogger("capture4d")
    sheet = {view: p.starts[f"{view}_start"] for view in VIEWS}
    cue, frames = _cue(w, p.window)
    by_keypoints = _by_keypoints(w, p, frames)
    # The evidence is a log file: Snakemake keeps it when this job fails (and deletes outputs).
    evidence = snakemake.log.evidence
    plot_evidence(evidence, cue, by_keypoints, sheet)
    with atomic_path(snakemake.output.plot) as tmp:
        shutil.copyfile(evidence, tmp)

    proposals = {view: cue[view]["proposal"] for view in VIEWS}
    cue_offset = proposals["v2"]["start"] - proposals["v1"]["start"]
    agreement = cue_offset - by_keypoints["offset"]
    agree = abs(agreement) <= p.max_estimate_gap_frames
    both = (
        f"the cue vanishes at v1 {proposals['v1']['start']}, v2 {proposals['v2']['start']} (v2 - v1 = "
        f"{cue_offset:+d}); the keypoints agree best at v2 - v1 = {by_keypoints['offset']:+.2f}"
    )
    where = f"{p.sheet} (scene {w.scene!r}, sequence {w.sequence!r}"
    if not agree:
        log.warning(
            "%s): the two sync estimates disagree by %.1f frames: %s; check %s", where, agreement, both, evidence
        )
    missing = [view for view in VIEWS if sheet[view] is None]
    if missing:
        raise InputError(f"{where}, field {missing[0] + '_start'!r}): not annotated yet; {both} (evidence: {evidence})")
    for view in VIEWS:
        if sheet[view] >= frames[view]:
            raise InputError(
                f"{where}, field '{view}_start'): {sheet[view]} is past the end of {view}, "
                f"which has {frames[view]} frames"
            )
        gap = abs(sheet[view] - proposals[view]["start"])
        if gap > p.max_disagreement_frames:
            log.warning(
                "%s, field '%s_start'): the sheet says %d but the cue vanishes at %d; check %s",
                where,
                view,
                sheet[view],
                proposals[view]["start"],
                evidence,
            )
    sheet_offset = sheet["v2"] - sheet["v1"]
    if abs(sheet_offset - by_keypoints["offset"]) > p.max_disagreement_frames:
        log.warning(
            "%s): the sheet's v2_start - v1_start is %+d but the keypoints agree best at %+.2f; check %s",
            where,
            sheet_offset,
            by_keypoints["offset"],
            evidence,
        )
    count = common_interval(sheet, frames)
    log.info(
        "%s/%s: %d synchronised frames from v1 %d and v2 %d; %s",
        w.scene,
        w.sequence,
        count,
        sheet["v1"],
        sheet["v2"],
        both,
    )
    confidence = min(by_keypoints["confidence"], *(proposals[v]["confidence"] for v in VIEWS)) if agree else 0.0
    write_json(
        snakemake.output.sync,
        {
            "frames": count,
            "start": sheet,
            "fps": read_json(snakemake.input.views[0])["fps"],
            "proposal": proposals,  # the cue's, per view
            "keypoints": {k: by_keypoints[k] for k in ("offset", "cost_px", "second_cost_px", "confidence")},
            "cue_offset": cue_offset,
            "agreement_frames": agreement,
            "estimates_agree": agree,
            "confidence": confidence,
            "disagreement_frames": {v: sheet[v] - proposals[v]["start"] for v in VIEWS},
            "sheet_vs_keypoints_frames": sheet_offset - by_keypoints["offset"],
            "evidence": evidence,
        },
    )


run_stage(snakemake.log[0], main)
