"""Speed of the body fit, before and after, in one run on this machine.

  ./run python bench/perf.py [--before main] [--frames 150 300 450 600 1200] [--before-frames ...]
                             [--pair-frames 450] [--pair-fits after] [--profile-frames 450]

Inputs: the demo's triangulated keypoints, cameras and height map (results/demo/seq0, after
`snakemake --until triangulate`) and its truth (groundtruth/demo/seq0). Lengths up to the
demo's 450 frames are its first frames; longer ones the motion repeated, played forwards,
backwards, forwards, so it stays continuous.

0. A profile of each fit (``--profile-frames``, the demo's 450 by default): wall seconds per
   stage and phase (Jacobians, each term's rows, the damped solve, trial evaluations), by
   wrapping the fit module's functions (``_fit_profile.py``).
1. Fit time per length, before (the fit of git ref ``--before``, extracted with
   ``git archive`` into a temporary folder) and after (this checkout), each fit in its own
   process with 2 threads (the rule runs on 1, which was as fast on the demo), with W-MPJPE, WA-MPJPE and foot sliding
   against the truth (as `evaluate` measures them) beside each.
2. CPU time of two fits run side by side on the machine's cores against the two run one
   after the other, before and after (``--pair-frames`` frames each).
3. Per-rule wall time and peak memory from benchmarks/, where present.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import ROOT, print_table, rule_benchmarks

SEQ = ROOT / "results/demo/seq0"
TRUTH = ROOT / "groundtruth/demo/seq0"
THREADS = 2  # the rule runs on 1 (no slower on the demo); 2 shows that idle threads do not spin


def _repeat(array, frames: int, axis: int = 0):
    """The first ``frames`` of the sequence played forwards, backwards, forwards ... along ``axis``."""
    import numpy as np

    n = array.shape[axis]
    index = np.arange(frames) % (2 * n)
    index = np.where(index < n, index, 2 * n - 1 - index)
    return np.take(array, index, axis=axis)


def worker(frames: int, out: Path, profile: bool = False) -> None:
    """One fit in this process: imports whichever ``capture4d`` is first on the path; with
    ``profile``, its phases timed (``_fit_profile``)."""
    try:  # the rule's thread setting (main has it too), before torch is imported
        from capture4d.logs import limit_threads

        limit_threads(THREADS)
    except ImportError:  # an older fit: what fit_body did then
        import torch

        torch.set_num_threads(THREADS)
    import inspect

    import numpy as np
    import torch
    import yaml

    import capture4d
    from capture4d.body.lbs import BodyModel
    from capture4d.body.model_file import STANDIN, load_body_model
    from capture4d.human.fit import FitWeights, fit, keypoint_weights
    from capture4d.geometry import projection_matrices

    config = yaml.safe_load((Path(capture4d.__file__).parents[1] / "config.yaml").read_text())["fit"]  # its own
    # The truth's frames (450 of the demo's 462 synchronised ones: repeated with the same period as the truth)
    count = len(np.load(TRUTH / "body.npz")["joints"])
    tri = dict(np.load(SEQ / "keypoints3d.npz"))
    tri = {"joints": tri["joints"][:count], "valid": tri["valid"][:count], "keypoints2d": tri["keypoints2d"][:, :count]}
    P = np.stack(
        [
            projection_matrices(c["K"], c["c2w"])[:count]
            for c in (np.load(SEQ / v / "cameras.npz") for v in ("v1", "v2"))
        ]
    )
    heightmap = dict(np.load(ROOT / "results/demo/scene/heightmap.npz"))
    fps = json.loads((SEQ / "sync.json").read_text())["fps"]
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    extra = {k: config[k] for k in ("tolerance",) if k in config and k in inspect.signature(fit).parameters}
    profiler = None
    if profile:
        import capture4d.human.fit as fit_module
        from _fit_profile import FitProfile

        profiler = FitProfile(fit_module).install()
        fit = fit_module.fit
    start, cpu = time.perf_counter(), time.process_time()
    body = fit(
        model,
        _repeat(tri["joints"], frames),
        keypoint_weights(_repeat(tri["valid"], frames)),
        _repeat(tri["keypoints2d"], frames, 1),
        _repeat(P, frames, 1),
        heightmap,
        fps,
        FitWeights(**config["weights"]),
        None,
        (config["iterations_stage_a"], config["iterations_stage_b"]),
        "cpu",
        **extra,
    )
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    np.savez(
        out,
        joints=body["joints"],
        feet=body["feet"],
        wall_s=wall,
        cpu_s=cpu,
        iterations=json.dumps(body.get("iterations", {})),
        profile=json.dumps(profiler.rows() if profiler else []),
    )


def _launch(package: Path | None, frames: int, out: Path, profile: bool = False) -> subprocess.Popen:
    env = dict(os.environ)
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME"):
        env.pop(name, None)  # each fit sets its own, as its rule does
    env["PYTHONPATH"] = os.pathsep.join(str(p) for p in (package or ROOT, ROOT / "bench"))
    command = [sys.executable, __file__, "--worker", str(frames), str(out), *(["profile"] if profile else [])]
    return subprocess.Popen(command, env=env, cwd=ROOT)


def _run(jobs, profile: bool = False) -> list[dict]:
    """Start every (package, frames) together, wait for all; their timings and results."""
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        outs = [Path(tmp) / f"{i}.npz" for i in range(len(jobs))]
        procs = [_launch(package, frames, out, profile) for (package, frames), out in zip(jobs, outs)]
        for proc in procs:
            if proc.wait():
                raise SystemExit(f"a fit worker failed ({proc.args})")
        return [dict(np.load(out)) for out in outs]


def _accuracy(result: dict, frames: int, fps: float) -> dict:
    import numpy as np

    from capture4d.human import evaluate as metrics

    truth = np.load(TRUTH / "body.npz")
    joints, feet = _repeat(truth["joints"], frames), _repeat(truth["feet"], frames)
    return {
        "w_mpjpe_mm": metrics.w_mpjpe(result["joints"], joints),
        "wa_mpjpe_mm": metrics.wa_mpjpe(result["joints"], joints),
        "foot_sliding_mm": metrics.foot_sliding_mm(result["feet"], metrics.truth_contact(feet, fps)),
    }


def profiles(before: Path, frames: int) -> None:
    for name, package in (("before", before), ("after", None)):
        result = _run([(package, frames)], profile=True)[0]
        print_table(
            f"Profile of the {name} fit, {frames} frames ({THREADS} threads; wall {float(result['wall_s']):.1f} s, "
            f"CPU {float(result['cpu_s']):.1f} s, steps {result['iterations']}): inclusive wall s per phase and stage",
            ("stage", "phase", "calls", "wall_s", "pct_of_stage"),
            [tuple(row) for row in json.loads(str(result["profile"]))],
        )


def lengths(before: Path, frame_counts: list[int], before_counts: list[int], fps: float) -> None:
    rows, first = [], {}
    for frames in frame_counts:
        for name, package in (("before", before), ("after", None)):
            if name == "before" and frames not in before_counts:
                continue
            result = _run([(package, frames)])[0]
            wall = float(result["wall_s"])
            first.setdefault(name, (frames, wall))
            base_frames, base_wall = first[name]
            rows.append(
                (
                    frames,
                    name,
                    wall,
                    float(result["cpu_s"]),
                    wall / base_wall,
                    frames / base_frames,
                    *_accuracy(result, frames, fps).values(),
                    str(result["iterations"]),
                )
            )
            print(*rows[-1], flush=True)
    print_table(
        f"Fit time per length (one process per fit, {THREADS} threads; relative to the shortest)",
        (
            "frames",
            "fit",
            "wall_s",
            "cpu_s",
            "time_x",
            "frames_x",
            "w_mpjpe_mm",
            "wa_mpjpe_mm",
            "foot_sliding_mm",
            "iterations",
        ),
        rows,
    )


def side_by_side(before: Path, frames: int, fits: list[str]) -> None:
    rows = []
    for name, package in (("before", before), ("after", None)):
        if name not in fits:
            continue
        start = time.perf_counter()
        alone = _run([(package, frames)]) + _run([(package, frames)])
        alone_wall = time.perf_counter() - start
        start = time.perf_counter()
        together = _run([(package, frames)] * 2)
        together_wall = time.perf_counter() - start
        alone_cpu = sum(float(r["cpu_s"]) for r in alone)
        together_cpu = sum(float(r["cpu_s"]) for r in together)
        rows.append((name, alone_wall, alone_cpu, together_wall, together_cpu, together_cpu / alone_cpu))
        print(*rows[-1], flush=True)
    print_table(
        f"Two fits of {frames} frames ({THREADS} threads each) on {os.cpu_count()} cores: one after the other "
        "vs side by side (CPU summed over both fits' processes)",
        ("fit", "sequential_wall_s", "sequential_cpu_s", "side_by_side_wall_s", "side_by_side_cpu_s", "cpu_ratio"),
        rows,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--before", default="main", help="git ref of the fit to compare with")
    parser.add_argument("--frames", type=int, nargs="*", default=[150, 300, 450, 600, 1200])
    parser.add_argument(
        "--before-frames",
        type=int,
        nargs="*",
        default=None,
        help="the lengths the before fit runs at (default: all of --frames)",
    )
    parser.add_argument("--pair-frames", type=int, default=450)
    parser.add_argument(
        "--pair-fits",
        nargs="*",
        default=["before", "after"],
        choices=["before", "after"],
        help="which fits run the side-by-side check",
    )
    parser.add_argument("--profile-frames", type=int, default=450, help="frames of the profiled fits (0: none)")
    parser.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(int(args.worker[0]), Path(args.worker[1]), args.worker[2:] == ["profile"])
        return
    if not (SEQ / "keypoints3d.npz").exists() or not (TRUTH / "body.npz").exists():
        raise SystemExit(
            "bench/perf.py needs the demo's results up to triangulate: ./run snakemake --cores 2 --until triangulate"
        )
    fps = json.loads((SEQ / "sync.json").read_text())["fps"]
    commit = subprocess.run(
        ["git", "rev-parse", "--short", args.before], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()
    print(f"before: the fit of {args.before} ({commit}); after: this checkout; {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(
            ["git", "archive", args.before, "capture4d", "config.yaml"], cwd=ROOT, capture_output=True, check=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        if args.profile_frames:
            profiles(Path(tmp), args.profile_frames)
        if args.frames:
            lengths(Path(tmp), args.frames, args.frames if args.before_frames is None else args.before_frames, fps)
        if args.pair_frames:
            side_by_side(Path(tmp), args.pair_frames, args.pair_fits)
    rows = rule_benchmarks(ROOT / "benchmarks") if (ROOT / "benchmarks").exists() else []
    if rows:
        print_table("Per-rule wall time and peak memory (benchmark: files)", ("rule", "wall_s", "max_rss_MiB"), rows)


if __name__ == "__main__":
    main()
