"""Planning a dataset: the DAG of a generated sheet of many sequences, as a dry run.

  ./run python bench/dag.py [--rows 1000] [--per-scene 10] [--profile profiles/slurm]

Writes a sheet of ROWS sequences (PER_SCENE sequences per scene) and the files a dry run
reads (empty stand-ins for each scan's cameras.json and each phone's intrinsics.json and
trajectory.json: the dry run checks that they exist, nothing reads them), then times
`snakemake -n` with the default target and prints the job count, and how many cluster
jobs the groups make of them.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from _common import ROOT, print_table
from capture4d.sheet import write_sequences


def write_dataset(workdir: Path, rows: int, per_scene: int) -> None:
    config = yaml.safe_load((ROOT / "config.yaml").read_text())  # the other keys at the schema's defaults
    config.update(data_root="data", sequences="data/sequences.tsv", markers="data/markers.tsv", truth_root="")
    config.setdefault("demo", {})["enabled"] = False
    config.setdefault("keypoints", {})["backend"] = "mediapipe"  # the detector reads frames; no ground truth
    (workdir / "config.yaml").write_text(yaml.safe_dump(config))
    sheet = []
    for i in range(rows):
        scene, sequence = f"scene{i // per_scene:04d}", f"take{i % per_scene:02d}"
        sheet.append(
            {
                "scene": scene,
                "sequence": sequence,
                "indoor": True,
                "v1_start": 10,
                "v2_start": 12,
                "failed": False,
                "contacts": "[[0, 0]]",
                "skills": "[]",
            }
        )
        for view in ("v1", "v2"):
            folder = workdir / "data" / scene / sequence / view
            folder.mkdir(parents=True)
            for name in ("intrinsics.json", "trajectory.json"):
                (folder / name).touch()
        (workdir / "data" / scene / "scene").mkdir(exist_ok=True)
        (workdir / "data" / scene / "scene" / "cameras.json").touch()
    write_sequences(workdir / "data/sequences.tsv", sheet)


def dry_run(workdir: Path, profile: str | None) -> tuple[float, float, str]:
    """Wall and CPU seconds of `snakemake -n`, and its output."""
    command = [
        sys.executable,
        "-m",
        "snakemake",
        "--snakefile",
        str(ROOT / "Snakefile"),
        "--directory",
        str(workdir),
        "-n",
        "--cores",
        "2",
    ]
    if profile:
        command += ["--profile", str(ROOT / profile)]
    # Python's bytecode cache as on any machine (some sandboxes switch it off: every run
    # would compile Snakemake's ~1000 modules again, 5-10 s).
    env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True, env=env)
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        sys.exit(result.stderr[-3000:])
    return seconds, after.ru_utime + after.ru_stime - cpu.ru_utime - cpu.ru_stime, result.stdout + result.stderr


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=1000)
    parser.add_argument("--per-scene", type=int, default=10)
    parser.add_argument("--profile", default="profiles/slurm", help="'' for none (the local scheduler)")
    args = parser.parse_args()
    print(
        f"{args.rows} sequences in {-(-args.rows // args.per_scene)} scenes, {os.cpu_count()} CPUs, "
        f"profile {args.profile or 'none'}"
    )
    rows = []
    with tempfile.TemporaryDirectory(prefix="capture4d_dag_") as tmp:
        warm = Path(tmp, "warm")  # a first, small dry run: imports compiled and cached
        warm.mkdir()
        write_dataset(warm, 2, 1)
        warm_seconds, _, _ = dry_run(warm, args.profile)
        workdir = Path(tmp, "dataset")
        workdir.mkdir()
        start = time.perf_counter()
        write_dataset(workdir, args.rows, args.per_scene)
        written = time.perf_counter() - start
        seconds, cpu, log = dry_run(workdir, args.profile)
        jobs = int(re.search(r"^total\s+(\d+)$", log, re.M).group(1))
        groups = len(re.findall(r"^\[.*\] Group job ", log, re.M))
        grouped = len(re.findall(r"^    \[.*\]\n    (?:local)?rule ", log, re.M))
        rows.append(("writing the sheet and stand-in files", f"{written:.1f} s"))
        rows.append(("snakemake -n, 2 sequences (warm-up)", f"{warm_seconds:.1f} s"))
        rows.append(("snakemake -n (parse, plan, print): wall", f"{seconds:.1f} s"))
        rows.append(("snakemake -n: CPU (user + system)", f"{cpu:.1f} s"))
        rows.append(("jobs", jobs))
        rows.append(("of them in group jobs", f"{grouped} in {groups} group jobs"))
        rows.append(("cluster submissions (jobs - grouped + groups, less rule all)", jobs - grouped + groups - 1))
    print_table("Planning", ("", "value"), rows)


if __name__ == "__main__":
    main()
