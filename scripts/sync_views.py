"""Rule sync_views: the common interval of both views; a proposal for both start indices."""
import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
from pathlib import Path

import numpy as np

from capture4d.io import InputError, read_image, read_json, write_json
from capture4d.logs import run_stage
from capture4d.views import VIEWS
from capture4d.sheet import sequence_row
from capture4d.views.sync import common_interval, cue_scores, plot_evidence, propose_start



def main():
    w, p = snakemake.wildcards, snakemake.params
    log = logging.getLogger("capture4d")
    row = sequence_row(snakemake.input.sheet, w.scene, w.sequence)
    sheet = {view: row[f"{view}_start"] for view in VIEWS}
    scores, proposals, frames = {}, {}, {}
    for view, folder, meta in zip(VIEWS, snakemake.input.frames, snakemake.input.views):
        frames[view] = read_json(meta)["frames"]
        images = sorted(Path(folder).glob("*.jpg"))
        scores[view] = np.array([cue_scores(read_image(path, w.scene, w.sequence)) for path in images])
        proposals[view] = propose_start(scores[view][:, 0], scores[view][:, 1], p.window)
    plot_evidence(snakemake.output.plot, scores, proposals, sheet)
    where = f"{snakemake.input.sheet} (scene {w.scene!r}, sequence {w.sequence!r}"
    missing = [view for view in VIEWS if sheet[view] is None]
    if missing:
        proposal = ", ".join(f"{v}_start={proposals[v]['start']}" for v in VIEWS)
        raise InputError(f"{where}, field {missing[0] + '_start'!r}): not annotated yet; the cue proposes {proposal} "
                         f"(evidence: {snakemake.output.plot})")
    for view in VIEWS:
        if sheet[view] >= frames[view]:
            raise InputError(f"{where}, field '{view}_start'): {sheet[view]} is past the end of {view}, "
                             f"which has {frames[view]} frames")
        gap = abs(sheet[view] - proposals[view]["start"])
        if gap > p.max_disagreement_frames:
            log.warning("%s, field '%s_start'): the sheet says %d but the cue vanishes at %d; check %s",
                        where, view, sheet[view], proposals[view]["start"], snakemake.output.plot)
    count = common_interval(sheet, frames)
    log.info("%s/%s: %d synchronised frames from v1 %d and v2 %d", w.scene, w.sequence, count, sheet["v1"], sheet["v2"])
    write_json(snakemake.output.sync, {
        "frames": count, "start": sheet, "proposal": proposals,
        "fps": read_json(snakemake.input.views[0])["fps"],
        "disagreement_frames": {v: sheet[v] - proposals[v]["start"] for v in VIEWS}})


run_stage(snakemake.log[0], main)
