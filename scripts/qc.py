"""Rule qc: one sequence's QC figures, numbers with pass/warn checks, and its overview page."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
import shutil

from capture4d.human.stance import StanceSettings
from capture4d.contracts import Body, Cameras, HeightMap, Keypoints3D
from capture4d.io import atomic_path, read_json, write_json
from capture4d.logs import run_stage
from capture4d.qc.overview import key_numbers, overview_html
from capture4d.qc.sequence import sequence_qc
from capture4d.views import VIEWS

FIGURES = ("registration", "keypoints", "fit_losses", "feet", "top_view")


def main():
    i, o, w = snakemake.input, snakemake.output, snakemake.wildcards
    contact = read_json(i.contact)
    qc = sequence_qc(
        registrations={v: read_json(path) for v, path in zip(VIEWS, i.registrations)},
        cameras={v: Cameras.load(path).as_dict() for v, path in zip(VIEWS, i.cameras)},
        aligned_cameras={v: Cameras.load(path).as_dict() for v, path in zip(VIEWS, i.aligned_cameras)},
        keypoints3d=Keypoints3D.load(i.keypoints3d).as_dict(),
        body=Body.load(i.body).as_dict(),
        fit_report=read_json(i.fit),
        sync=read_json(i.sync),
        contact=contact,
        heightmap=HeightMap.load(i.heightmap).as_dict(),
        thresholds=snakemake.params.thresholds,
        figure_paths={name: o[name] for name in FIGURES},
        stance=StanceSettings(**snakemake.params.stance),
    )
    with atomic_path(o.sync) as tmp:
        shutil.copyfile(i.sync_plot, tmp)
    qc["figures"] = {name: o[name] for name in (*FIGURES, "sync")}
    evaluation = read_json(i.evaluation) if i.get("evaluation") else None
    if evaluation:  # ground truth exists: the 2D detector's error against it, per view
        qc["keypoints_2d_vs_truth"] = evaluation["keypoints_2d"]
    write_json(o.qc, qc)
    rows = key_numbers(qc, contact, read_json(i.replay), evaluation)
    page = overview_html(f"QC of {w.scene}/{w.sequence}", qc["status"], rows, qc["figures"])
    with atomic_path(o.overview) as tmp:
        tmp.write_text(page)
    warned = [name for name, c in qc["checks"].items() if c["flag"] == "warn"]
    logging.getLogger("capture4d").info(
        "%s/%s: QC %s%s", w.scene, w.sequence, qc["status"], f" ({', '.join(warned)})" if warned else ""
    )


run_stage(snakemake.log[0], main)
