"""Triangulation on real detections: Pose2Sim's demo session S00, trial T02 (two people, four
calibrated static phones, a real detector's BODY_25B keypoints, 100 frames at 60 fps).

  ./run python bench/realdata.py [--data DIR] [--pose2sim PYTHON] [--no-fit]

It measures this checkout, with this checkout's configuration (config.yaml, the schema's
defaults for the keys it leaves out); to compare two versions, run it in both checkouts.

For each of the 6 camera pairs and each person: a plain confidence-weighted DLT per frame
(every detection, weight = confidence), the project's triangulation (the triangulate rule's
settings), and the fitted body's keypoints (the fit_body rule's fit, with its settings, on
that triangulation; unless ``--no-fit``), each against Pose2Sim's own 4-camera triangulation
(the reference, itself a per-frame DLT from all cameras) on the 19 keypoints both layouts
have. Errors are taken on the same joint-frames: those the plain DLT triangulates. Coverage:
the share of the reference's joint-frames a method keeps (the plain DLT: those both views
detect). Each error is split in world axes into its constant, varying and fast parts by
``capture4d.human.evaluate.error_parts`` (eval.json's split, there in the body's axes).

First, what the reference is: the plain weighted DLT of all four cameras reproduces it (a
camera left out where Pose2Sim dropped one as inconsistent), so each pair's error against it
is the pair's disagreement with the other two cameras: a constant part (each camera's own
calibration offset) no method on two views can see, and, in a pair's worst joint-frames, a
detection the other cameras outvoted. Those detections are shown beside the kept ones: how far
they lie from the reference and whether they jump in time (they do not: a temporal prior
cannot tell them from motion).

Throughput on two cameras (frames/s): warm (best of 5) and the first call in a fresh
process (imports timed apart), beside Pose2Sim's ``triangulate_all`` on the same two cameras
and person (its own reading of the JSON files included), when ``--pose2sim`` names a Python
that has pose2sim installed (a separate environment: ``uv venv /tmp/p2s && uv pip install
--python /tmp/p2s pose2sim``).

The trial has no scan: the fit stands each person on a flat floor at the 5th percentile of
their own triangulated heels' and big toes' height (P1 stands about 0.9 m above P2's floor).

The keypoints are undistorted with the calibration's distortion (OpenCV's model; the
correction is printed) for every method here; Pose2Sim runs with its default
(``undistort_points = false``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
import tempfile
import time
import tomllib
import warnings
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np
import torch

from _common import ROOT, SHARED_DATA, checkout_config, print_table
from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import load_body_model
from capture4d.body.skeleton import KEYPOINT_INDEX
from capture4d.geometry import dlt, project_points
from capture4d.human.evaluate import FAST_S, contact_recall_precision, error_parts, fast_window_frames
from capture4d.human.fit import fit, keypoint_weights
from capture4d.human.stance import foot_contact
from capture4d.human.triangulate import triangulate_keypoints
from capture4d.keypoints.imported import read_openpose
from capture4d.settings import FitBody, Stance, Triangulate, from_config

FPS = 60.0
# Reference marker -> KEYPOINTS name (the reference's Neck and Head have no KEYPOINTS entry).
REFERENCE = {
    "RHip": "right_hip",
    "RKnee": "right_knee",
    "RAnkle": "right_ankle",
    "RBigToe": "right_big_toe",
    "RSmallToe": "right_small_toe",
    "RHeel": "right_heel",
    "LHip": "left_hip",
    "LKnee": "left_knee",
    "LAnkle": "left_ankle",
    "LBigToe": "left_big_toe",
    "LSmallToe": "left_small_toe",
    "LHeel": "left_heel",
    "Nose": "nose",
    "RShoulder": "right_shoulder",
    "RElbow": "right_elbow",
    "RWrist": "right_wrist",
    "LShoulder": "left_shoulder",
    "LElbow": "left_elbow",
    "LWrist": "left_wrist",
}
JOINTS = [KEYPOINT_INDEX[name] for name in REFERENCE.values()]
# The shared data beside the checkout (or beside the worktrees' folder).
DATA = next((d for d in (SHARED_DATA, ROOT.parents[1] / "shared" / "data") if d.is_dir()), SHARED_DATA)


def read_calibration(path: Path) -> list[dict]:
    cameras = []
    for name, cam in tomllib.loads(path.read_text()).items():
        if name == "metadata":
            continue
        R, _ = cv2.Rodrigues(np.asarray(cam["rotation"], float))
        cameras.append(
            {
                "name": name,
                "K": np.asarray(cam["matrix"], float),
                "dist": np.asarray(cam["distortions"], float),
                "Rt": np.hstack([R, np.asarray(cam["translation"], float)[:, None]]),
            }
        )
    return cameras


def read_reference(path: Path) -> np.ndarray:
    """(T, 23, 3) reference keypoints in the calibration's world; NaN for those the reference lacks."""
    lines = path.read_text().splitlines()
    names = [n for n in lines[3].split("\t")[2:] if n]
    rows = np.array(
        [[float(v) for v in line.split("\t")[2 : 2 + 3 * len(names)]] for line in lines[5:] if line.strip()]
    )
    out = np.full((len(rows), len(KEYPOINT_INDEX), 3), np.nan)
    for m, name in enumerate(names):
        if name in REFERENCE:
            x, y, z = rows[:, 3 * m : 3 * m + 3].T
            out[:, KEYPOINT_INDEX[REFERENCE[name]]] = np.stack([z, x, y], -1)  # the README's axis swap
    return out


def read_detections(data: Path, cameras: list[dict], person: int) -> tuple[np.ndarray, float]:
    """(C, T, 23, 3) undistorted keypoints of ``people[person]``, and the largest correction in pixels."""
    views, shift = [], 0.0
    for c, cam in enumerate(cameras):
        files = sorted((data / "keypoints" / f"cam{c + 1:02d}_json").glob("*.json"))
        kp = read_openpose(files, f"camera {cam['name']}", layout="body_25b", person=person)
        seen = kp[..., 2] > 0
        pts = cv2.undistortPoints(kp[seen][:, None, :2], cam["K"], cam["dist"], P=cam["K"])[:, 0]
        shift = max(shift, float(np.abs(pts - kp[seen][:, :2]).max()))
        kp[seen, :2] = pts
        views.append(kp)
    return np.stack(views), shift


def errors_mm(joints: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return 1000 * np.linalg.norm(joints - reference, axis=-1)[mask]


def error_parts_mm(joints: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> dict:
    """The error on the joint-frames ``mask`` split by ``error_parts`` in world axes (a pair's
    calibration offset against the other cameras' is constant there), in mm: ``constant``, the
    median over joints of each joint's constant part (what neither a per-frame nor a temporal
    method can change); ``varying`` and ``fast``, each joint-frame's varying part (what a temporal
    method can change, against a reference whose own per-joint offset it cannot) and its fast part
    (what changes within ``FAST_S``: jitter, a detection wrong for a frame or two, which a temporal
    prior removes; what changes more slowly it cannot tell from motion)."""
    columns = [j for j in JOINTS if mask[:, j].any()]
    errors = np.where(mask[:, columns, None], joints[:, columns] - reference[:, columns], np.nan)
    parts = error_parts(errors, FPS)
    measured = mask[:, columns]
    return {
        "constant": 1000 * float(np.median(np.linalg.norm(parts["constant"], axis=-1))),
        "varying": 1000 * np.linalg.norm(parts["varying"], axis=-1)[measured],
        "fast": 1000 * np.linalg.norm(parts["fast"], axis=-1)[measured],
    }


def outvoted_detections(person: str, keypoints, P_all, reference, truth, subsets, nearest) -> list[tuple]:
    """Per camera, the detections the reference left out (the other cameras outvoted them) beside
    those it kept: how far each lies from the reference's reprojection, how far from its own
    track's median over ``FAST_S`` (a detection wrong for a frame or two stands out there), and
    how many frames in a row a joint stays left out."""
    rows = []
    window = fast_window_frames(FPS)
    for c in range(len(P_all)):
        seen = truth & (keypoints[c, ..., 2] > 0)
        out = seen & np.array([c not in s for s in subsets])[nearest]
        offset = np.linalg.norm(project_points(np.nan_to_num(reference), P_all[c]) - keypoints[c, ..., :2], axis=-1)
        track = np.where(seen[..., None], keypoints[c, ..., :2], np.nan)
        padded = np.pad(track, ((window // 2, window // 2), (0, 0), (0, 0)), mode="edge")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # joints missing in a whole window
            own = np.nanmedian(np.lib.stride_tricks.sliding_window_view(padded, window, axis=0), axis=-1)
        change = np.linalg.norm(keypoints[c, ..., :2] - own, axis=-1)
        runs = [
            len(r)
            for j in range(out.shape[1])
            for r in np.split(out[:, j], np.flatnonzero(np.diff(out[:, j])) + 1)
            if r[0]
        ]
        kept = seen & ~out
        rows.append(
            (
                person,
                f"cam{c + 1}",
                int(out.sum()),
                median(offset[out]),
                median(offset[kept]),
                median(change[out]),
                median(change[kept]),
                median(np.array(runs)),
                max(runs, default=0),
            )
        )
    return rows


def pair_contact(result: dict, settings: Stance) -> np.ndarray:
    """(T, 4) the foot contact fit_body would hold still, from a pair's triangulation ``result``."""
    floor = flat_floor(result["joints"], result["valid"])
    return foot_contact(result["joints"], FPS, floor, result["valid"], settings)


def stance_rows(pair: str, person: str, found: np.ndarray, on_reference: np.ndarray) -> tuple:
    """A pair's foot contact ``found`` against the same rule on the reference (the trial has no
    true contact): the share of frames they agree on, and of the reference's contact frames found
    (recall) and of the found ones the reference has."""
    shares = contact_recall_precision(found, on_reference)
    return (
        pair,
        person,
        100 * float(on_reference.mean()),
        100 * float((found == on_reference).mean()),
        *(float("nan") if shares[k] is None else 100 * shares[k] for k in ("recall", "precision")),
    )


def flat_floor(joints: np.ndarray, valid: np.ndarray, cell_m: float = 0.1) -> dict:
    """A height map (capture4d.contracts.HeightMap's fields) of a flat floor under the person, at
    the 5th percentile of their triangulated heels' and big toes' height."""
    feet = [KEYPOINT_INDEX[f"{side}_{part}"] for side in ("left", "right") for part in ("heel", "big_toe")]
    z = joints[:, feet, 2][valid[:, feet]]
    lo, hi = np.nanmin(joints[..., :2][valid], 0) - 1.0, np.nanmax(joints[..., :2][valid], 0) + 1.0
    x, y = np.arange(lo[0], hi[0], cell_m), np.arange(lo[1], hi[1], cell_m)
    floor = float(np.percentile(z, 5))
    return {"height": np.full((len(y), len(x)), floor), "x": x, "y": y, "cell_m": np.float64(cell_m), "floor_z": floor}


def reference_subsets(keypoints: np.ndarray, P_all: np.ndarray, reference: np.ndarray) -> tuple[list, np.ndarray]:
    """The plain weighted DLT of every subset of two or more cameras against the reference (the
    nearest per joint-frame tells which cameras the reference was triangulated from): the
    subsets, and their errors (S, T, J) in mm."""
    cameras = range(len(P_all))
    subsets = [s for n in range(2, len(P_all) + 1) for s in itertools.combinations(cameras, n)]
    errors = np.stack(
        [
            np.linalg.norm(
                dlt(P_all[list(s)], keypoints[list(s), ..., :2], keypoints[list(s), ..., 2]) - reference, axis=-1
            )
            for s in subsets
        ]
    )
    return subsets, 1000 * errors


def reference_check(person: str, keypoints: np.ndarray, P_all: np.ndarray, reference: np.ndarray, truth) -> tuple:
    """How far the all-camera weighted DLT is from the reference, the share of joint-frames some
    camera was left out of it (Pose2Sim drops a camera whose reprojection error is too large),
    and the reference's mean reprojection offset in each camera (px; the cameras' mutual
    inconsistency, which no two of them can see)."""
    subsets, errors = reference_subsets(keypoints, P_all, reference)
    nearest = np.where(np.isfinite(errors), errors, np.inf).argmin(0)
    every = errors[-1][truth]
    offsets = []
    for c, P in enumerate(P_all):
        seen = truth & (keypoints[c, ..., 2] > 0)
        X = np.concatenate([reference, np.ones(reference.shape[:-1] + (1,))], -1)[seen]
        x = X @ P[0].T
        offsets.append(np.linalg.norm((x[:, :2] / x[:, 2:] - keypoints[c][seen][:, :2]).mean(0)))
    row = (
        person,
        median(every[np.isfinite(every)]),
        100 * float(np.mean(every < 1.0)),
        100 * float(np.mean(nearest[truth] != len(subsets) - 1)),
        " ".join(f"{o:.1f}" for o in offsets),
    )
    return row, subsets, nearest


def worst_left_out(pair, e_dlt_all: np.ndarray, same: np.ndarray, subsets: list, nearest: np.ndarray) -> float:
    """Share (%) of the plain DLT's worst tenth of joint-frames where the reference left out one
    of the pair's own cameras: there one of the pair's detections is what the others disagree with."""
    worst = same & (e_dlt_all > np.percentile(e_dlt_all[same], 90))
    left_out = np.array([not set(pair) <= set(s) for s in subsets])[nearest]
    return 100 * float(left_out[worst].mean())


def fitted_keypoints(result: dict, P: np.ndarray, settings: FitBody, contact: np.ndarray) -> np.ndarray:
    """(T, 23, 3) the keypoints of the body fit_body would fit to this triangulation with its
    ``settings`` (on the CPU, without a GMM prior), holding the feet still on ``contact``
    (``pair_contact``)."""
    floor = flat_floor(result["joints"], result["valid"])
    out = fit(
        BodyModel(load_body_model(settings.body_model.path), dtype=torch.float64),
        result["joints"],
        keypoint_weights(result["valid"]),
        result["keypoints"],
        P,
        floor,
        FPS,
        fit_weights=settings.weights,
        iterations=(settings.iterations_stage_a, settings.iterations_stage_b),
        tolerance=settings.tolerance,
        contact=contact,
    )
    return out["keypoints"]


def median(values: np.ndarray) -> float:
    return float(np.median(values)) if len(values) else float("nan")


FRESH = """
import json, sys, time
t0 = time.perf_counter()
sys.path[:0] = [{root!r}, {bench!r}]
import numpy as np
import realdata
from capture4d.human.triangulate import triangulate_keypoints
from capture4d.settings import Triangulate
t1 = time.perf_counter()
cams = realdata.read_calibration(realdata.Path({data!r}) / "calibration.toml")
kp, _ = realdata.read_detections(realdata.Path({data!r}), cams, {person})
P = np.stack([np.tile(c["K"] @ c["Rt"], (kp.shape[1], 1, 1)) for c in cams])[list({pair})]
kp = kp[list({pair})]
t2 = time.perf_counter()
triangulate_keypoints(kp, P, {fps}, Triangulate(**{tri!r}))
t3 = time.perf_counter()
print(json.dumps({{"import_s": t1 - t0, "read_s": t2 - t1, "first_call_s": t3 - t2}}))
"""


def time_fresh(data: Path, pair, person: int, settings: Triangulate) -> dict:
    """The first call of the triangulation in a fresh Python process (imports and reading timed apart)."""
    code = FRESH.format(
        root=str(ROOT),
        bench=str(ROOT / "bench"),
        data=str(data),
        pair=pair,
        person=person,
        fps=FPS,
        tri=asdict(settings),
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])


POSE2SIM = """
import json, time, logging
t0 = time.perf_counter()
import tomllib
from Pose2Sim.triangulation import triangulate_all
t1 = time.perf_counter()
logging.disable(logging.CRITICAL)
config = tomllib.loads(open({config!r}).read())
config["project"].update(project_dir={project!r}, multi_person=False, frame_range="all", frame_rate=60)
config["pose"]["pose_model"] = "BODY_25B"
config["triangulation"].update(make_c3d=False, undistort_points=False)
times = []
for _ in range(3):
    start = time.perf_counter()
    triangulate_all(config)
    times.append(time.perf_counter() - start)
print(json.dumps({{"import_s": t1 - t0, "first_call_s": times[0], "warm_s": min(times[1:])}}))
"""


def time_pose2sim(python: str, data: Path, pair: tuple[int, int]) -> dict:
    """Pose2Sim's triangulate_all on two cameras, person P1 (people[0]), in a scratch project."""
    package = subprocess.run(
        [python, "-c", "import Pose2Sim, os; print(os.path.dirname(Pose2Sim.__file__))"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    project = Path(tempfile.mkdtemp(prefix="p2s-bench-"))
    calibration = tomllib.loads((data / "calibration.toml").read_text())
    lines = []
    for k, c in enumerate(pair):
        cam = calibration[f"cam_{c + 1:02d}"]
        lines += [f"[cam_{k + 1:02d}]", f'name = "cam_{k + 1:02d}"']
        lines += [
            f"{key} = {json.dumps(cam[key])}" for key in ("size", "matrix", "distortions", "rotation", "translation")
        ]
        lines += ["fisheye = false", ""]
    (project / "calibration").mkdir()
    (project / "calibration" / "Calib.toml").write_text(
        "\n".join(lines + ["[metadata]", "adjusted = false", "error = 0.0", ""])
    )
    for folder in ("pose", "pose-associated"):
        for k, c in enumerate(pair):
            target = project / folder / f"cam{k + 1:02d}_json"
            target.mkdir(parents=True)
            for f in sorted((data / "keypoints" / f"cam{c + 1:02d}_json").glob("*.json")):
                (target / f.name.replace(f"cam{c + 1:02d}", f"cam{k + 1:02d}")).write_bytes(f.read_bytes())
    code = POSE2SIM.format(config=str(Path(package) / "Demo_SinglePerson" / "Config.toml"), project=str(project))
    out = subprocess.run([python, "-c", code], capture_output=True, text=True, cwd=project)
    if out.returncode:
        raise RuntimeError(f"Pose2Sim failed: {out.stderr.strip().splitlines()[-1:]}")
    trc = sorted(project.rglob("*.trc"))
    if not trc:
        raise RuntimeError(f"Pose2Sim wrote no .trc in {project}")
    return {**json.loads(out.stdout.strip().splitlines()[-1]), "trc": trc[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=DATA / "pose2sim-s00-t02")
    parser.add_argument("--pose2sim", default="", help="a Python with pose2sim installed (e.g. /tmp/p2s/bin/python)")
    parser.add_argument("--no-fit", action="store_true", help="leave out the fitted body (12 fits, minutes)")
    args = parser.parse_args()
    config = checkout_config()
    tri, fitting = from_config(Triangulate, config), from_config(FitBody, config)
    stance = fitting.stance
    cams = read_calibration(args.data / "calibration.toml")
    rows, speed, varying, fitted, checks, left_out, outvoted, stances = [], [], [], [], [], [], [], []
    for person in (0, 1):
        keypoints, shift = read_detections(args.data, cams, person)
        reference = read_reference(args.data / "reference" / f"P{person + 1}.trc")
        frames = min(len(reference), keypoints.shape[1])
        keypoints, reference = keypoints[:, :frames], reference[:frames]
        print(f"P{person + 1}: {frames} frames, undistortion moved keypoints by at most {shift:.2f} px")
        P_all = np.stack([np.tile(c["K"] @ c["Rt"], (frames, 1, 1)) for c in cams])
        truth = np.zeros(reference.shape[:2], bool)
        truth[:, JOINTS] = np.isfinite(reference[:, JOINTS]).all(-1)
        check, subsets, nearest = reference_check(f"P{person + 1}", keypoints, P_all, reference, truth)
        checks.append(check)
        outvoted += outvoted_detections(f"P{person + 1}", keypoints, P_all, reference, truth, subsets, nearest)
        seen = np.isfinite(reference).all(-1)
        on_reference = foot_contact(
            np.nan_to_num(reference), FPS, flat_floor(np.nan_to_num(reference), seen), seen, stance
        )
        for pair in itertools.combinations(range(len(cams)), 2):
            kp, P = keypoints[list(pair)], P_all[list(pair)]
            plain = dlt(P, kp[..., :2], kp[..., 2])
            same = truth & np.isfinite(plain).all(-1)
            result = triangulate_keypoints(kp, P, FPS, tri)
            timings = []
            for _ in range(5):
                start = time.perf_counter()
                triangulate_keypoints(kp, P, FPS, tri)
                timings.append(time.perf_counter() - start)
            e_dlt, e_new = errors_mm(plain, reference, same), errors_mm(result["joints"], reference, same)
            e_dlt_all = 1000 * np.linalg.norm(plain - reference, axis=-1)
            parts_dlt, parts_new = (
                error_parts_mm(plain, reference, same),
                error_parts_mm(result["joints"], reference, same),
            )
            left_out.append(
                (
                    f"{pair[0] + 1}-{pair[1] + 1}",
                    f"P{person + 1}",
                    worst_left_out(pair, e_dlt_all, same, subsets, nearest),
                )
            )
            row = [
                f"{pair[0] + 1}-{pair[1] + 1}",
                f"P{person + 1}",
                np.median(e_dlt),
                np.percentile(e_dlt, 90),
                100 * same.sum() / truth.sum(),
                np.median(e_new),
                np.percentile(e_new, 90),
                100 * (result["valid"] & truth).sum() / truth.sum(),
                np.median(e_new) / np.median(e_dlt),
                np.percentile(e_new, 90) / np.percentile(e_dlt, 90),
                median(errors_mm(result["joints"], reference, truth & result["valid"] & ~same)),
                parts_dlt["constant"],
                int(result["swapped"].sum()),
                result["iterations"],
            ]
            rows.append(tuple(row))
            v_dlt, v_new, f_dlt, f_new = (
                parts_dlt["varying"],
                parts_new["varying"],
                parts_dlt["fast"],
                parts_new["fast"],
            )
            varying.append(
                (
                    f"{pair[0] + 1}-{pair[1] + 1}",
                    f"P{person + 1}",
                    np.median(v_dlt),
                    np.percentile(v_dlt, 90),
                    np.median(v_new),
                    np.percentile(v_new, 90),
                    np.median(v_new) / np.median(v_dlt),
                    np.percentile(v_new, 90) / np.percentile(v_dlt, 90),
                    np.median(f_dlt),
                    np.median(f_new),
                    np.median(f_new) / np.median(f_dlt),
                )
            )
            speed.append((f"{pair[0] + 1}-{pair[1] + 1}", f"P{person + 1}", frames / min(timings)))
            contact = pair_contact(result, stance)
            stances.append(stance_rows(f"{pair[0] + 1}-{pair[1] + 1}", f"P{person + 1}", contact, on_reference))
            if not args.no_fit:
                body = fitted_keypoints(result, P, fitting, contact)
                e_fit, parts_fit = errors_mm(body, reference, same), error_parts_mm(body, reference, same)
                v_fit = parts_fit["varying"]
                fitted.append(
                    (
                        f"{pair[0] + 1}-{pair[1] + 1}",
                        f"P{person + 1}",
                        np.median(e_fit),
                        np.percentile(e_fit, 90),
                        np.median(e_fit) / np.median(e_dlt),
                        np.percentile(e_fit, 90) / np.percentile(e_dlt, 90),
                        parts_fit["constant"],
                        np.median(v_fit),
                        np.percentile(v_fit, 90),
                        np.median(v_fit) / np.median(v_dlt),
                        np.percentile(v_fit, 90) / np.percentile(v_dlt, 90),
                    )
                )
            if person == 0 and pair == (0, 1):
                counts = dict(zip(result["status_names"].tolist(), result["status_counts"].tolist()))
                print(f"cameras 1-2, P1: joint-frames by status {counts}")
    header = [
        "pair",
        "person",
        "dlt_med_mm",
        "dlt_p90_mm",
        "dlt_cov_%",
        "new_med_mm",
        "new_p90_mm",
        "new_cov_%",
        "med_ratio",
        "p90_ratio",
        "new_med_extra_mm",
        "dlt_constant_med_mm",
        "swaps",
        "iters",
    ]
    print_table(
        "What the reference is: the plain weighted DLT of all 4 cameras against it, the share of joint-frames "
        "a subset of the cameras reproduces better (Pose2Sim left a camera out), and its mean reprojection "
        "offset in each camera",
        ("person", "dlt4_med_mm", "dlt4_within_1mm_%", "camera_left_out_%", "offset_px_cam1..4"),
        checks,
    )
    print_table(
        "The plain DLT's worst tenth of joint-frames of each pair: the share where the reference left out one "
        "of the pair's own cameras (a detection the other two cameras disagree with, and the pair cannot tell)",
        ("pair", "person", "worst_left_out_%"),
        left_out,
    )
    print_table(
        "The detections the reference left out, per camera, beside those it kept (px): their distance from "
        f"the reference's reprojection, their change from their own track's median over {FAST_S:.2f} s (a "
        "detection wrong for a frame or two stands out there), and the frames in a row a joint stays left out",
        (
            "person",
            "camera",
            "left_out",
            "out_offset_px",
            "kept_offset_px",
            "out_change_px",
            "kept_change_px",
            "run_median",
            "run_max",
        ),
        outvoted,
    )
    print_table(
        "Two-view triangulation against the 4-camera reference (errors on the joint-frames the plain DLT "
        "has; new_med_extra_mm: on the new method's joint-frames the plain DLT lacks; dlt_constant_med_mm: "
        "the plain DLT's error that is the same in every frame, median over joints, see error_parts_mm)",
        tuple(header),
        rows,
    )
    ok = all(r[8] <= 0.9 and r[9] <= 0.8 and r[7] >= 95 for r in rows)
    print(
        f"done criteria (median <= 0.9x, p90 <= 0.8x of the plain DLT, coverage >= 95 %) on every pair and person: {ok}"
    )
    print_table(
        "The varying part: each joint's error less its mean over the trial (what the reference's own "
        "per-joint offset leaves to a method), same joint-frames; and its fast part, less its running mean "
        f"over {FAST_S:.2f} s (what a temporal prior removes)",
        (
            "pair",
            "person",
            "dlt_var_med_mm",
            "dlt_var_p90_mm",
            "new_var_med_mm",
            "new_var_p90_mm",
            "var_med_ratio",
            "var_p90_ratio",
            "dlt_fast_med_mm",
            "new_fast_med_mm",
            "fast_med_ratio",
        ),
        varying,
    )
    if fitted:
        print_table(
            "The fitted body's keypoints against the reference (same joint-frames; ratios to the plain DLT): "
            "the whole error, its constant part (the body model's keypoints are not the detector's) and "
            "the varying part",
            (
                "pair",
                "person",
                "fit_med_mm",
                "fit_p90_mm",
                "med_ratio",
                "p90_ratio",
                "fit_constant_med_mm",
                "fit_var_med_mm",
                "fit_var_p90_mm",
                "var_med_ratio",
                "var_p90_ratio",
            ),
            fitted,
        )
    print_table(
        "Foot contact (fit.stance: what the fit holds still) from each pair's triangulation against the same "
        "rule on the reference (heel and big toe of each foot; there is no true contact here)",
        ("pair", "person", "reference_contact_%", "agree_%", "recall_%", "precision_%"),
        stances,
    )
    print_table("Throughput, warm (best of 5), 2 cameras, 100 frames", ("pair", "person", "frames_per_s"), speed)
    pair = (0, 1)
    fresh = [(f"new, P{person + 1}", time_fresh(args.data, pair, person, tri)) for person in (0, 1)]
    rows = [(name, t["import_s"], t["first_call_s"], frames / t["first_call_s"]) for name, t in fresh]
    if args.pose2sim:
        try:
            t = time_pose2sim(args.pose2sim, args.data, pair)
            rows.append(
                (
                    "Pose2Sim triangulate_all (reads its JSON)",
                    t["import_s"],
                    t["first_call_s"],
                    frames / t["first_call_s"],
                )
            )
            rows.append(("Pose2Sim triangulate_all, warm", float("nan"), t["warm_s"], frames / t["warm_s"]))
            # Pose2Sim's own two-camera result against the reference, on the plain DLT's joint-frames.
            theirs = read_reference(t["trc"])[:frames]
            kp, reference = (
                read_detections(args.data, cams, 0)[0][list(pair), :frames],
                read_reference(args.data / "reference" / "P1.trc")[:frames],
            )
            P = np.stack([np.tile(cams[c]["K"] @ cams[c]["Rt"], (frames, 1, 1)) for c in pair])
            same = np.isfinite(dlt(P, kp[..., :2], kp[..., 2])).all(-1) & np.isfinite(reference).all(-1)
            same[:, [j for j in range(same.shape[1]) if j not in JOINTS]] = False
            same &= np.isfinite(theirs).all(-1)
            mine = triangulate_keypoints(kp, P, FPS, tri)["joints"]
            print_table(
                "Cameras 1-2, P1: Pose2Sim's own two-camera triangulation against the reference",
                ("method", "median_mm", "p90_mm", "joint_frames"),
                [
                    (name, median(e), np.percentile(e, 90), int(same.sum()))
                    for name, e in (
                        ("Pose2Sim triangulate_all", errors_mm(theirs, reference, same)),
                        ("new", errors_mm(mine, reference, same)),
                    )
                ],
            )
            for name, mine in fresh[:2]:
                print(f"first call: {name} / Pose2Sim's (P1) = {t['first_call_s'] / mine['first_call_s']:.1f}x")
        except (RuntimeError, subprocess.CalledProcessError, FileNotFoundError) as err:
            print(f"Pose2Sim could not be timed: {err}")
    print_table(
        "First call in a fresh process, cameras 1-2 (imports apart; 'new' reads the JSON before "
        "the call; Pose2Sim in its single-person mode triangulates P1)",
        ("method", "import_s", "call_s", "frames_per_s"),
        rows,
    )


if __name__ == "__main__":
    main()
