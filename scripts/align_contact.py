"""Rule align_contact: body and cameras moved together so the feet meet the contact markers."""

import _checkout  # noqa: F401  (puts this checkout's package on the path)
import logging
from dataclasses import replace

import numpy as np
import torch

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import load_body_model
from capture4d.contracts import Cameras
from capture4d.geometry import project, scan_reprojection_px
from capture4d.human import contact
from capture4d.io import read_json, read_npz, write_json, write_npz
from capture4d.logs import run_stage
from capture4d.sheet import read_markers
from capture4d.views import VIEWS

BODY_KEYS = ("global_orient", "body_pose", "betas", "transl", "joints", "keypoints", "feet")


def _markers(scene: str) -> tuple[dict, dict]:
    """Marker positions and where each came from: the user's markers.tsv wins over detection."""
    positions, sources = {}, {}
    files = [("detected", snakemake.input.detected_markers)]
    if snakemake.input.get("markers"):
        files.append(("markers.tsv", snakemake.input.markers))
    for source, path in files:
        for row in read_markers(path):
            if row["scene"] == scene:
                positions[row["id"]] = np.array([row["x"], row["y"], row["z"]])
                sources[row["id"]] = source
    return positions, sources


def _scan_check(cameras: list[Cameras], sync: dict):
    """M -> the median reprojection (px) of the scan points the registered frames matched, with
    both views' cameras moved by M (register_views' matches, in synchronised frames)."""
    matches = []
    for path, view in zip(snakemake.input.registrations, VIEWS):
        data = read_npz(path, ("point_frame", "points2D", "points3D"))
        matches.append((data["point_frame"] - sync["start"][view], data["points2D"], data["points3D"]))

    def scan_px(M: np.ndarray) -> float:
        return max(
            scan_reprojection_px(contact.transform_cameras(M, cam.c2w), cam.K, *match)
            for cam, match in zip(cameras, matches)
        )

    return scan_px


def main():
    w, p = snakemake.wildcards, snakemake.params
    log = logging.getLogger("capture4d")
    where = f"{p.sheet} (scene {w.scene!r}, sequence {w.sequence!r})"
    body = read_npz(snakemake.input.body, BODY_KEYS)
    cameras = [Cameras.load(path) for path in snakemake.input.cameras]
    sync = read_json(snakemake.input.sync)
    fps = sync["fps"]
    model = BodyModel(load_body_model(p.body_model), dtype=torch.float64)
    feet = body["feet"]  # heels and big toes: the contact points come from them (capture4d.body.soles)

    markers, sources = _markers(w.scene)
    proposed = contact.propose_contacts(feet, markers, fps, **p.propose)
    for c in proposed:
        log.info(
            "%s: proposed contact at frame %d (%s): marker %d under %s, %.3f m",
            where,
            c["frame"],
            c["where"],
            c["marker"],
            "both feet" if c["foot"] == "both" else f"the {c['foot']} foot",
            c["distance_m"],
        )
    annotated = p.contacts
    used = annotated
    if not annotated and p.use_proposed:
        used = [{"frame": c["frame"], "marker": c["marker"], "foot": c["foot"]} for c in proposed]
    report = {
        "annotated": annotated,
        "proposed": proposed,
        "method": p.method,
        "gate_m": p.gate_m,
        "tolerance_m": p.tolerance_m,
        "scan_gate_px": p.scan_gate_px,
        "markers": {str(i): {"position": markers[i], "source": sources[i]} for i in sorted(markers)},
    }
    M = np.eye(4)
    if not used:
        report.update(status="skipped", reason="no contacts annotated" + (" or proposed" if p.use_proposed else ""))
    else:
        contacts = contact.resolve_contacts(used, markers, len(feet), where)
        M, decision = contact.decide_alignment(
            feet, contacts, p.method, p.tolerance_m, p.gate_m, _scan_check(cameras, sync), p.scan_gate_px
        )
        report.update(decision)
        if decision["status"] != "aligned":
            level = logging.INFO if decision["status"] == "within_tolerance" else logging.WARNING
            log.log(level, "%s: %s", where, contact.explain_kept(decision, p.tolerance_m, p.gate_m, p.scan_gate_px))

    aligned = contact.move_body(M, body, model.rest_joints(torch.as_tensor(body["betas"]))[0].numpy())
    # Check the promise: the re-posed body seen by the moved cameras projects where it did.
    moved_joints = model.pose(aligned)["joints"]
    new_c2w = [contact.transform_cameras(M, cam.c2w) for cam in cameras]
    change = max(
        np.abs(project(moved_joints[i], cam.K, c2w[i])[0] - project(body["joints"][i], cam.K, cam.c2w[i])[0]).max()
        for cam, c2w in zip(cameras, new_c2w)
        for i in range(len(moved_joints))
    )
    report["projection_change_px"] = float(change)
    log.info(
        "%s: %s",
        where,
        {
            k: report.get(k)
            for k in (
                "status",
                "residual_before_m",
                "residual_after_m",
                "yaw_deg",
                "translation_m",
                "projection_change_px",
            )
        },
    )

    full = dict(np.load(snakemake.input.body, allow_pickle=False))
    full.update(aligned)
    write_npz(snakemake.output.body, **full)
    for cam, path_out, c2w in zip(cameras, snakemake.output.cameras, new_c2w):
        replace(cam, c2w=c2w).save(path_out)
    write_json(snakemake.output.report, report)


run_stage(snakemake.log[0], main)
