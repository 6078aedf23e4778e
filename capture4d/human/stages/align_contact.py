"""Rule align_contact: The paper's contact alignment: yaw and translation moving body and cameras
onto the markers."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from ...body.lbs import BodyModel
from ...body.model_file import load_body_model
from ...contracts import Body, Cameras
from ...geometry import project, scan_reprojection_px
from ...io import read_json, read_npz, write_json
from ...settings import AlignContact
from ...sheet import marker_positions
from ...views import VIEWS
from .. import contact

log = logging.getLogger("capture4d")


LOGGED = ("status", "residual_before_m", "residual_after_m", "yaw_deg", "translation_m", "projection_change_px")


def read_scene_markers(scene: str, detected: str | Path, annotated: str | Path | None) -> tuple[dict, dict]:
    """Marker positions and where each came from: the user's markers.tsv (``annotated``) wins over detection."""
    positions, sources = {}, {}
    files = [("detected", detected)] + ([("markers.tsv", annotated)] if annotated else [])
    for source, path in files:
        found = marker_positions(path, scene)
        positions.update(found)
        sources.update(dict.fromkeys(found, source))
    return positions, sources


def scan_check(cameras: list[Cameras], registrations: list[str], sync: dict) -> Callable[[np.ndarray], float]:
    """M -> the median reprojection (px) of the scan points the registered frames matched, with
    both views' cameras moved by M (register_views' matches, in synchronised frames)."""
    matches = []
    for path, view in zip(registrations, VIEWS):
        data = read_npz(path, ("point_frame", "points2D", "points3D"))
        matches.append((data["point_frame"] - sync["start"][view], data["points2D"], data["points3D"]))

    def scan_px(M: np.ndarray) -> float:
        return max(
            scan_reprojection_px(contact.transform_cameras(M, cam.c2w), cam.K, *match)
            for cam, match in zip(cameras, matches)
        )

    return scan_px


def _contacts_to_use(proposed: list[dict], annotated: list[dict], use_proposed: bool, where: str) -> list[dict]:
    """The annotated contacts, or where there are none (and the settings allow) the proposed ones."""
    for c in proposed:
        foot = "both feet" if c["foot"] == "both" else f"the {c['foot']} foot"
        log.info(
            "%s: proposed contact at frame %d (%s): marker %d under %s, %.3f m",
            *(where, c["frame"], c["where"], c["marker"], foot, c["distance_m"]),
        )
    if annotated or not use_proposed:
        return annotated
    return [{"frame": c["frame"], "marker": c["marker"], "foot": c["foot"]} for c in proposed]


def _decide(feet, markers, contacts, scan_px, s: AlignContact, where: str) -> tuple[np.ndarray, dict]:
    """The transform to apply (identity unless aligned) on ``contacts`` (annotated or proposed),
    and the report's decision."""
    if not contacts:
        reason = "no contacts annotated" + (" or proposed" if s.use_proposed else "")
        return np.eye(4), {"status": "skipped", "reason": reason}
    resolved = contact.resolve_contacts(contacts, markers, len(feet), where)
    M, decision = contact.decide_alignment(feet, resolved, s.method, s.tolerance_m, s.gate_m, scan_px, s.scan_gate_px)
    if decision["status"] != "aligned":
        level = logging.INFO if decision["status"] == "within_tolerance" else logging.WARNING
        explained = contact.explain_kept(decision, s.tolerance_m, s.gate_m, s.scan_gate_px)
        log.log(level, "%s: %s", where, explained)
    return M, decision


def _projection_change_px(moved: np.ndarray, body: Body, cameras: list[Cameras], new_c2w: list[np.ndarray]) -> float:
    """The most any joint's projection moves between the body seen by the cameras and the re-posed
    moved body's joints (``moved``) seen by the moved cameras: the alignment promises it does not."""
    return float(
        max(
            np.abs(project(moved[i], cam.K, c2w[i])[0] - project(body.joints[i], cam.K, cam.c2w[i])[0]).max()
            for cam, c2w in zip(cameras, new_c2w)
            for i in range(len(moved))
        )
    )


def align_contact(
    body_path: str | Path,
    camera_paths: list[str],
    registrations: list[str],
    sync_path: str | Path,
    markers: tuple[dict, dict],
    outputs: tuple[str | Path, list[str], str | Path],
    settings: AlignContact,
    annotated: list[dict],
    where: str,
) -> None:
    """The paper's contact alignment: the fitted body and both views' cameras moved together by one
    yaw and translation so that the feet meet the contact markers (``markers``: positions and
    sources, ``read_scene_markers``) at the sheet's ``annotated`` contacts (``contact`` decides
    whether); write the moved ``Body``, each view's moved ``Cameras`` and the
    report (``outputs``); ``where`` names the sequence in messages."""
    body = Body.load(body_path)
    cameras = [Cameras.load(path) for path in camera_paths]
    sync = read_json(sync_path)
    model = BodyModel(load_body_model(settings.body_model.path), dtype=torch.float64)
    positions, sources = markers
    proposed = contact.propose_contacts(body.feet, positions, sync["fps"], **asdict(settings.propose))
    used = _contacts_to_use(proposed, annotated, settings.use_proposed, where)
    M, decision = _decide(body.feet, positions, used, scan_check(cameras, registrations, sync), settings, where)
    report = {
        "annotated": annotated,
        "proposed": proposed,
        "method": settings.method,
        "gate_m": settings.gate_m,
        "tolerance_m": settings.tolerance_m,
        "scan_gate_px": settings.scan_gate_px,
        "markers": {str(i): {"position": positions[i], "source": sources[i]} for i in sorted(positions)},
        **decision,
    }
    rest_pelvis = model.rest_joints(torch.as_tensor(body.betas))[0].numpy()
    moved = Body(**contact.move_body(M, body.as_dict(), rest_pelvis))
    new_c2w = [contact.transform_cameras(M, cam.c2w) for cam in cameras]
    # Check the promise: the re-posed body seen by the moved cameras projects where it did.
    posed = model.pose(moved.smpl())["joints"]
    report["projection_change_px"] = _projection_change_px(posed, body, cameras, new_c2w)
    log.info("%s: %s", where, {k: report.get(k) for k in LOGGED})
    body_out, cameras_out, report_out = outputs
    moved.save(body_out)
    for cam, path, c2w in zip(cameras, cameras_out, new_c2w):
        replace(cam, c2w=c2w).save(path)
    write_json(report_out, report)
