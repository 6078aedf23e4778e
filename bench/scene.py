"""Scene-branch benchmark: accuracy, sparse-model figures, time and memory.

  ./run python bench/scene.py [--force] [--data ../shared/data]

1. The demo capture through the workflow: mesh accuracy against the true room,
   the sparse model's figures, and each rule's wall time and peak memory.
2. 7-Scenes 'head' (real Kinect depth): TSDF fusion at the given poses, then the
   fused mesh rendered back at those poses against the input depth.
3. Herz-Jesu P8: pycolmap incremental reconstruction against the true cameras,
   after a similarity alignment of the camera centres.
4. Herz-Jesu P8 the workflow's way (``--only herzjesu-registration``): the even photos are
   the scan (a sparse model triangulated at their true poses, as ``scene_colmap`` builds
   it), the odd ones are registered into it frame by frame (as ``register_views`` does); per
   SIFT first octave of the scan and of the registered photos, the registered cameras'
   errors against the truth, the model's points and the time, on the photos halved to
   1536x1024 (a phone frame's size).
"""

from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import open3d as o3d
import pycolmap

from _common import ROOT, SHARED_DATA, print_table, rule_benchmarks, run_workflow
from capture4d.geometry import invert, pixel_corner_intrinsics, rotation_angle_deg, umeyama
from capture4d.io import read_depth
from capture4d.scene.colmap import (
    extract_and_match,
    extraction_options,
    reconstruct_incremental,
    triangulate_known_poses,
)
from capture4d.scene.frames import Scan, ScanFrame
from capture4d.scene.tsdf import fuse
from capture4d.views.absolute_pose import register_frame, scene_bank
from capture4d.views.frames import ViewMeta, upright_intrinsics


def demo(force: bool) -> None:
    run_workflow(["results/demo/scene/eval.json"], force)
    result = json.loads((ROOT / "results/demo/scene/eval.json").read_text())
    rows = [
        (
            key,
            result[key]["chamfer_m"] * 100,
            result[key]["fscore_2cm"],
            result[key]["fscore_5cm"],
            result[key]["accuracy_m"] * 100,
            result[key]["completeness_m"] * 100,
        )
        for key in ("mesh", "mesh_raw")
    ]
    print_table(
        "Demo scene mesh vs ground truth (visible surface)",
        ("mesh", "chamfer_cm", "F@2cm", "F@5cm", "accuracy_cm", "completeness_cm"),
        rows,
    )
    print_table(
        "Demo sparse model",
        ("points", "mean_reproj_px", "mean_track_length", "registered/images"),
        [
            (
                result["colmap_points"],
                result["colmap_mean_reproj_px"],
                result["colmap_mean_track_length"],
                f"{result['colmap_registered']}/{result['colmap_images']}",
            )
        ],
    )
    rows = rule_benchmarks(ROOT / "benchmarks")
    rows = [r for r in rows if r[0] == "demo_capture" or r[0].startswith("demo/scene")]
    rows.append(("total", sum(r[1] for r in rows), max(r[2] for r in rows)))
    print_table("Demo per-rule wall time and peak memory (benchmark: files)", ("rule", "wall_s", "max_rss_MiB"), rows)


def seven_scenes(folder: Path) -> None:
    frames_dir = folder / "frames"
    K = np.loadtxt(folder / "camera-intrinsics.txt")
    frames = []
    for pose in sorted(frames_dir.glob("frame-*.pose.txt")):
        stem = pose.name.replace(".pose.txt", "")
        frames.append(ScanFrame(f"{stem}.color.jpg", f"{stem}.depth.png", K, 640, 480, np.loadtxt(pose)))
    scan = Scan(frames_dir, frames, 0.001)
    start = time.perf_counter()
    mesh = fuse(scan, "7scenes-head", voxel_m=0.01, sdf_trunc_m=0.1, depth_trunc_m=4.0)  # release defaults
    fuse_s = time.perf_counter() - start
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    errors, coverage = [], []
    for frame in frames:
        depth = read_depth(frames_dir / frame.depth, 0.001)
        depth[depth > 10] = 0  # 65535 marks no reading in 7-Scenes
        rays = scene.create_rays_pinhole(
            o3d.core.Tensor(pixel_corner_intrinsics(K)), o3d.core.Tensor(invert(frame.c2w)), 640, 480
        )
        hit = scene.cast_rays(rays)["t_hit"].numpy()
        direction = rays.numpy()[..., 3:]
        forward = frame.c2w[:3, 2]
        rendered = hit * (direction @ forward)  # distance along the optical axis
        valid = (depth > 0) & (depth < 4.0)
        both = valid & np.isfinite(rendered)
        errors.append(np.abs(rendered[both] - depth[both]))
        coverage.append(both.sum() / max(valid.sum(), 1))
    err = np.concatenate(errors)
    print_table(
        "7-Scenes head: fused mesh rendered back vs input Kinect depth",
        ("frames", "triangles", "fuse_s", "median_abs_mm", "p90_abs_mm", "rendered/valid_px"),
        [
            (
                len(frames),
                len(mesh.triangles),
                fuse_s,
                np.median(err) * 1000,
                np.percentile(err, 90) * 1000,
                float(np.mean(coverage)),
            )
        ],
    )


def herzjesu(folder: Path) -> None:
    truth = _herzjesu_truth(folder)
    K = next(iter(truth.values()))[0]
    params = f"{K[0, 0]},{K[1, 1]},{K[0, 2]},{K[1, 2]}"
    with tempfile.TemporaryDirectory() as work:
        start = time.perf_counter()
        model = reconstruct_incremental(folder / "images", Path(work), threads=2, camera_params=params)
        sfm_s = time.perf_counter() - start
    names, est_c, est_r, gt_c, gt_r = [], [], [], [], []
    for image in model.images.values():
        if image.name not in truth or not image.has_pose:
            continue
        c2w = invert(np.vstack([image.cam_from_world().matrix(), [0, 0, 0, 1]]))
        names.append(image.name)
        est_c.append(c2w[:3, 3])
        est_r.append(c2w[:3, :3])
        gt_c.append(truth[image.name][1][:3, 3])
        gt_r.append(truth[image.name][1][:3, :3])
    est_c, gt_c = np.array(est_c), np.array(gt_c)
    scale, rot, trans = umeyama(est_c, gt_c)
    centre_err = np.linalg.norm(scale * est_c @ rot.T + trans - gt_c, axis=1)
    rot_err = rotation_angle_deg(rot @ np.array(est_r), np.array(gt_r))
    extent = np.linalg.norm(gt_c.max(0) - gt_c.min(0))
    print_table(
        "Herz-Jesu P8: pycolmap incremental SfM vs ground-truth cameras (similarity-aligned)",
        (
            "registered",
            "points",
            "reproj_px",
            "sfm_s",
            "centre_err_median_m",
            "centre_err_max_m",
            "rot_err_median_deg",
            "rot_err_max_deg",
            "camera_extent_m",
        ),
        [
            (
                f"{len(names)}/{len(truth)}",
                model.num_points3D(),
                model.compute_mean_reprojection_error(),
                sfm_s,
                float(np.median(centre_err)),
                float(centre_err.max()),
                float(np.median(rot_err)),
                float(rot_err.max()),
                float(extent),
            )
        ],
    )


def _herzjesu_truth(folder: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each photo's K and camera-to-world (``K R^T (X - C)``: R's columns are the camera's axes)."""
    truth = {}
    for path in sorted((folder / "gt_dense_cameras").glob("*.camera")):
        rows = np.loadtxt(path, max_rows=8)  # the 9th row, width and height, has two columns
        c2w = np.eye(4)
        c2w[:3, :3], c2w[:3, 3] = rows[4:7], rows[7]
        truth[path.name.replace(".camera", "")] = (rows[0:3], c2w)
    if not truth:
        raise SystemExit(f"{folder}: no gt_dense_cameras/*.camera (pass --data, the folder of herzjesu-p8)")
    return truth


def herzjesu_registration(folder: Path, scale: float = 0.5) -> None:
    truth = _herzjesu_truth(folder)
    rows = []
    with tempfile.TemporaryDirectory() as work:
        root = Path(work)
        frames = []
        for name, (K, c2w) in truth.items():
            image = cv2.imread(str(folder / "images" / name))
            full_height, full_width = image.shape[:2]
            image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            cv2.imwrite(str(root / name), image, [cv2.IMWRITE_JPEG_QUALITY, 95])
            # K of the resized photo as view_frames scales a phone's frames (about the pixel corner).
            Ks, width, height = upright_intrinsics(ViewMeta(K, full_width, full_height, 0.0, 0), scale)
            assert (width, height) == (image.shape[1], image.shape[0])
            frames.append(ScanFrame(name, None, Ks, width, height, c2w))
        scan = Scan(root, frames[0::2], 1.0)
        for scan_octave in (-1, 0):
            start = time.perf_counter()
            database = root / f"database_{scan_octave}.db"
            extract_and_match(scan, database, "exhaustive", 4096, 0, 2, 0.01, None, first_octave=scan_octave)
            model = triangulate_known_poses(scan, database, root / f"model_{scan_octave}", 2)
            scene_s = time.perf_counter() - start
            bank = scene_bank(model, database)
            for frame_octave in (-1, 0):
                options = extraction_options(4096, 1, frame_octave)
                extractor = pycolmap.FeatureExtractor.create(options, pycolmap.Device.cpu)
                centre, angle, inliers, seconds = [], [], [], 0.0
                for frame in frames[1::2]:
                    image = cv2.cvtColor(cv2.imread(str(root / frame.image)), cv2.COLOR_BGR2RGB)
                    start = time.perf_counter()
                    result = register_frame(
                        image, np.zeros(image.shape[:2], bool), frame.K, bank, extractor, 0.8, 6.0, 30
                    )
                    seconds += time.perf_counter() - start
                    if result is None:
                        continue
                    centre.append(np.linalg.norm(result["c2w"][:3, 3] - frame.c2w[:3, 3]))
                    angle.append(rotation_angle_deg(result["c2w"][:3, :3], frame.c2w[:3, :3]))
                    inliers.append(len(result["points2D"]))
                rows.append(
                    (
                        scan_octave,
                        frame_octave,
                        model.num_points3D(),
                        scene_s,
                        f"{len(centre)}/{len(frames[1::2])}",
                        np.median(centre) * 1000 if centre else float("nan"),
                        max(centre) * 1000 if centre else float("nan"),
                        np.median(angle) if angle else float("nan"),
                        np.median(inliers) if inliers else 0,
                        seconds / len(frames[1::2]),
                    )
                )
    print_table(
        "Herz-Jesu P8, 1536x1024: even photos as the scan (true poses), odd photos registered into it",
        (
            "scan_octave",
            "frame_octave",
            "points",
            "scene_s",
            "registered",
            "centre_med_mm",
            "centre_max_mm",
            "rot_med_deg",
            "inliers_med",
            "s_per_frame",
        ),
        rows,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=SHARED_DATA, help="folder with rgbd-7scenes-head, herzjesu-p8")
    parser.add_argument("--force", action="store_true", help="re-run the demo workflow from scratch")
    parser.add_argument("--only", choices=("demo", "7scenes", "herzjesu", "herzjesu-registration"))
    args = parser.parse_args()
    if args.only in (None, "demo"):
        demo(args.force)
    if args.only in (None, "7scenes"):
        seven_scenes(args.data / "rgbd-7scenes-head")
    if args.only in (None, "herzjesu"):
        herzjesu(args.data / "herzjesu-p8")
    if args.only in (None, "herzjesu-registration"):
        herzjesu_registration(args.data / "herzjesu-p8")
    print(
        f"\npeak memory of this script: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB "
        f"(children: {resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024:.0f} MiB)"
    )


if __name__ == "__main__":
    main()
