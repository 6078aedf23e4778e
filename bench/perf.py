"""Speed of this checkout's body fit on this machine.

  ./run python bench/perf.py [--frames 150 300 450 600 1200] [--pair-frames 450] [--profile-frames 450]

It measures this checkout's fit with its settings (config.yaml over the schema's defaults); to
compare two versions, run it in both checkouts (on the same machine, at a similar load).

Inputs: the demo's triangulated keypoints, cameras and height map (results/demo/seq0, after
`snakemake --until triangulate`) and its truth (groundtruth/demo/seq0). Lengths up to the
demo's 450 frames are its first frames; longer ones the motion repeated, played forwards,
backwards, forwards, so it stays continuous.

0. A profile of the fit (``--profile-frames``, the demo's 450 by default; 0: none): wall
   seconds per stage and phase (Jacobians, each term's rows, the damped solve, trial
   evaluations), by wrapping the fit module's functions (``_fit_profile.py``).
1. Fit time per length (``--frames``), each fit in its own process with 2 threads (the rule
   runs on 1, which was as fast on the demo), with W-MPJPE, WA-MPJPE and foot sliding against
   the truth (as `evaluate` measures them) beside each.
2. CPU time of two fits run side by side on the machine's cores against the two run one
   after the other (``--pair-frames`` frames each; 0: none).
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

from _common import ROOT, checkout_config, print_table, rule_benchmarks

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
    """One fit in this process; with ``profile``, its phases timed (``_fit_profile``)."""
    from capture4d.logs import limit_threads

    limit_threads(THREADS)  # as the rule's script does, before numpy and torch are imported
    import numpy as np
    import torch

    from capture4d.body.lbs import BodyModel
    from capture4d.body.model_file import STANDIN, load_body_model
    from capture4d.geometry import projection_matrices
    from capture4d.human.fit import fit, keypoint_weights
    from capture4d.settings import FitBody, from_config

    settings = from_config(FitBody, checkout_config())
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
        settings.weights,
        None,
        (settings.iterations_stage_a, settings.iterations_stage_b),
        "cpu",
        settings.tolerance,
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


def _launch(frames: int, out: Path, profile: bool = False) -> subprocess.Popen:
    env = dict(os.environ)
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME"):
        env.pop(name, None)  # each fit sets its own, as its rule does
    command = [sys.executable, __file__, "--worker", str(frames), str(out), *(["profile"] if profile else [])]
    return subprocess.Popen(command, env=env, cwd=ROOT)


def _run(jobs: list[int], profile: bool = False) -> list[dict]:
    """Start a fit of each length in ``jobs`` together, wait for all; their timings and results."""
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        outs = [Path(tmp) / f"{i}.npz" for i in range(len(jobs))]
        procs = [_launch(frames, out, profile) for frames, out in zip(jobs, outs)]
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


def profile(frames: int) -> None:
    result = _run([frames], profile=True)[0]
    print_table(
        f"Profile of the fit, {frames} frames ({THREADS} threads; wall {float(result['wall_s']):.1f} s, "
        f"CPU {float(result['cpu_s']):.1f} s, steps {result['iterations']}): inclusive wall s per phase and stage",
        ("stage", "phase", "calls", "wall_s", "pct_of_stage"),
        [tuple(row) for row in json.loads(str(result["profile"]))],
    )


def lengths(frame_counts: list[int], fps: float) -> None:
    rows, first = [], None
    for frames in frame_counts:
        result = _run([frames])[0]
        wall = float(result["wall_s"])
        first = first or (frames, wall)
        rows.append(
            (
                frames,
                wall,
                float(result["cpu_s"]),
                wall / first[1],
                frames / first[0],
                *_accuracy(result, frames, fps).values(),
                str(result["iterations"]),
            )
        )
        print(*rows[-1], flush=True)
    print_table(
        f"Fit time per length (one process per fit, {THREADS} threads; relative to the shortest)",
        (
            "frames",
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


def side_by_side(frames: int) -> None:
    start = time.perf_counter()
    alone = _run([frames]) + _run([frames])
    alone_wall = time.perf_counter() - start
    start = time.perf_counter()
    together = _run([frames] * 2)
    together_wall = time.perf_counter() - start
    alone_cpu = sum(float(r["cpu_s"]) for r in alone)
    together_cpu = sum(float(r["cpu_s"]) for r in together)
    print_table(
        f"Two fits of {frames} frames ({THREADS} threads each) on {os.cpu_count()} cores: one after the other "
        "vs side by side (CPU summed over both fits' processes)",
        ("sequential_wall_s", "sequential_cpu_s", "side_by_side_wall_s", "side_by_side_cpu_s", "cpu_ratio"),
        [(alone_wall, alone_cpu, together_wall, together_cpu, together_cpu / alone_cpu)],
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, nargs="*", default=[150, 300, 450, 600, 1200])
    parser.add_argument("--pair-frames", type=int, default=450, help="frames of each side-by-side fit (0: none)")
    parser.add_argument("--profile-frames", type=int, default=450, help="frames of the profiled fit (0: none)")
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
    print(f"the fit of {ROOT}; {os.cpu_count()} cores")
    if args.profile_frames:
        profile(args.profile_frames)
    if args.frames:
        lengths(args.frames, fps)
    if args.pair_frames:
        side_by_side(args.pair_frames)
    rows = rule_benchmarks(ROOT / "benchmarks") if (ROOT / "benchmarks").exists() else []
    if rows:
        print_table("Per-rule wall time and peak memory (benchmark: files)", ("rule", "wall_s", "max_rss_MiB"), rows)


if __name__ == "__main__":
    main()
