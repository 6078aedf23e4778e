"""Rule refine_cameras: Both phones' trajectories refined together: scene-point reprojection and
two-view human consistency."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ...contracts import Cameras, Keypoints2D
from ...io import (
    read_json,
    read_npz,
    write_json,
)
from ...settings import RefineCameras
from .. import VIEWS, read_synchronised
from ..refine import HumanTerm, ViewFit, refine_trajectories

log = logging.getLogger("capture4d")


def read_view_fit(path: str | Path, sync: dict, view: str, fps: float) -> ViewFit:
    """One view's registration (per raw frame) cut to the synchronised interval: frame
    numbers and the drift knots' times count from the interval's first frame."""
    data = read_npz(path, ("phone_c2w", "K", "point_frame", "points2D", "points3D"))
    start, count = sync["start"][view], sync["frames"]
    inside = (data["point_frame"] >= start) & (data["point_frame"] < start + count)
    frame = data["point_frame"] - start
    details = {
        int(f): {
            "points2D": data["points2D"][inside & (frame == f)],
            "points3D": data["points3D"][inside & (frame == f)],
        }
        for f in np.unique(frame[inside])
    }
    parameters: dict = {k[4:]: data[k] for k in data if k.startswith("fit_")}
    parameters["scale"], parameters["yaw"] = float(parameters["scale"]), float(parameters["yaw"])
    parameters["knots"] = parameters["knots"] - start / fps
    inliers = parameters["inlier_frames"] - start
    parameters["inlier_frames"] = inliers[(inliers >= 0) & (inliers < count)]
    phone = read_synchronised(path, ("phone_c2w",), sync, view)["phone_c2w"]
    return ViewFit(phone, details, data["K"], parameters)


def refine_cameras(
    files: tuple[list[str], list[str], list[str]],
    sync_path: str | Path,
    outputs: tuple[list[str], str | Path],
    s: RefineCameras,
    where: str,
) -> None:
    """Both phones' registrations cut to the synchronised interval and refined together
    (``refine.refine_trajectories``) into each view's ``Cameras``; ``files``: per view (VIEWS'
    order) the registrations, 2D keypoints and view.json; ``outputs``: each view's cameras.npz and
    the report."""
    registrations, keypoints, views = files
    sync = read_json(sync_path)
    fps = read_json(views[0])["fps"]
    fits = [read_view_fit(path, sync, view, fps) for path, view in zip(registrations, VIEWS)]
    observed = np.stack([Keypoints2D.load(path).synchronised(path, sync, view) for path, view in zip(keypoints, VIEWS)])
    human = HumanTerm(observed, s.human_weight, s.min_conf)
    cameras, report = refine_trajectories(fits, fps, s.drift_smoothness, human)
    log.info("%s cameras refined: %s", where, report)
    cameras_out, report_out = outputs
    for view, c2w, fit, path, meta_path in zip(VIEWS, cameras, fits, cameras_out, views):
        meta = read_json(meta_path)
        Cameras(
            frame_ids=np.arange(len(c2w)),
            view_frame_ids=sync["start"][view] + np.arange(len(c2w)),
            c2w=c2w,
            K=fit.K,
            width=meta["width"],
            height=meta["height"],
            registered_frames=np.array(sorted(fit.details)),
        ).save(path)
    write_json(report_out, report)
