"""Rule qc: Figures and pass/warn checks of one sequence: cameras, keypoints, fit, feet, paths,
sync; an overview page."""

from __future__ import annotations

import logging
import shutil
from dataclasses import dataclass
from pathlib import Path

from ...contracts import Body, Cameras, HeightMap, Keypoints3D
from ...io import atomic_path, read_json, write_json
from ...settings import Qc
from ...views import VIEWS
from ..captions import figure_caption
from ..overview import key_numbers, overview_html
from ..sequence import sequence_qc

log = logging.getLogger("capture4d")


FIGURES = ("registration", "keypoints", "fit_losses", "feet", "top_view")


@dataclass(frozen=True)
class QCFiles:
    """What QC reads: per view (VIEWS' order) the registration reports and the refined and aligned
    cameras; the sequence's keypoints, aligned body, fit report, sync and its plot, contact and
    replay reports; the scene's height map; the evaluation where there is ground truth."""

    registrations: list[str]
    cameras: list[str]
    aligned_cameras: list[str]
    keypoints3d: str | Path
    body: str | Path
    fit: str | Path
    sync: str | Path
    sync_plot: str | Path
    contact: str | Path
    replay: str | Path
    heightmap: str | Path
    evaluation: str | Path | None = None


def qc(files: QCFiles, outputs: dict, settings: Qc, name: str) -> None:
    """One sequence's QC figures, its numbers with pass/warn checks (``sequence_qc``) and its overview
    page: write qc.json, the figures and the overview page (``outputs``: qc, overview, sync and each of
    FIGURES, by name); ``name`` ('scene/sequence') titles the page."""
    contact = read_json(files.contact)
    qc = sequence_qc(
        registrations={v: read_json(path) for v, path in zip(VIEWS, files.registrations)},
        cameras={v: Cameras.load(path).as_dict() for v, path in zip(VIEWS, files.cameras)},
        aligned_cameras={v: Cameras.load(path).as_dict() for v, path in zip(VIEWS, files.aligned_cameras)},
        keypoints3d=Keypoints3D.load(files.keypoints3d).as_dict(),
        body=Body.load(files.body).as_dict(),
        fit_report=read_json(files.fit),
        sync=read_json(files.sync),
        contact=contact,
        heightmap=HeightMap.load(files.heightmap).as_dict(),
        settings=settings,
        figure_paths={figure: outputs[figure] for figure in FIGURES},
    )
    with atomic_path(outputs["sync"]) as tmp:
        shutil.copyfile(files.sync_plot, tmp)
    qc["figures"] = {figure: outputs[figure] for figure in (*FIGURES, "sync")}
    evaluation = read_json(files.evaluation) if files.evaluation else None
    if evaluation:  # ground truth exists: the 2D detector's error against it, per view
        qc["keypoints_2d_vs_truth"] = evaluation["keypoints_2d"]
    write_json(outputs["qc"], qc)
    rows = key_numbers(qc, contact, read_json(files.replay), evaluation)
    captions = {figure: figure_caption(figure, settings) for figure in qc["figures"]}
    page = overview_html(f"QC of {name}", qc["status"], rows, qc["figures"], captions)
    with atomic_path(outputs["overview"]) as tmp:
        tmp.write_text(page)
    warned = [check for check, c in qc["checks"].items() if c["flag"] == "warn"]
    log.info("%s: QC %s%s", name, qc["status"], f" ({', '.join(warned)})" if warned else "")
