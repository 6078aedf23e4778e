"""The workflow submitted to a real one-node SLURM cluster (tests/slurm/cluster.sh) with the
SLURM profile, against the local run of the same tiny capture."""

import json
import os
import re
import shutil
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from conftest import tiny_config, write_config

ROOT = Path(__file__).resolve().parents[1]
CLUSTER = ROOT / "tests/slurm/cluster.sh"
SYSTEM_CONF = Path("/etc/slurm/slurm.conf")
PID_FILES = ("munge/munged.pid", "slurmctld.pid", "slurmd.pid")
pytestmark = [pytest.mark.workflow, pytest.mark.slurm]


@contextmanager
def slurm_cluster(state: Path):
    """Start the cluster, yield its daemons' pids, and stop it whatever happens inside."""
    missing = [tool for tool in ("munged", "slurmctld", "slurmd", "sbatch", "squeue") if not shutil.which(tool)]
    if missing or os.geteuid() != 0:
        pytest.fail(
            f"the SLURM test needs root and Debian's slurm-wlm and munge (missing: {missing}); "
            "`./run pytest` installs them"
        )
    subprocess.run([str(CLUSTER), "start", str(state)], check=True, capture_output=True, text=True, timeout=120)
    try:
        yield {name: int((state / name).read_text()) for name in PID_FILES}
    finally:
        subprocess.run([str(CLUSTER), "stop", str(state)], check=True, capture_output=True, timeout=120)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}").is_dir() and "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()


def assert_stopped(pids: dict) -> None:
    assert not [name for name, pid in pids.items() if alive(pid)], "a daemon outlived the cluster"
    assert not SYSTEM_CONF.exists() and not SYSTEM_CONF.is_symlink()


def test_cluster_is_stopped_when_the_body_fails(tmp_path):
    pids = {}
    with pytest.raises(RuntimeError, match="job failed"):
        with slurm_cluster(tmp_path / "slurm") as started:
            pids = started
            assert all(alive(pid) for pid in pids.values())
            assert (
                "idle"
                in subprocess.run(
                    ["sinfo", "--noheader", "--format=%t"], capture_output=True, text=True, check=True
                ).stdout
            )
            raise RuntimeError("job failed")
    assert set(pids) == set(PID_FILES)
    assert_stopped(pids)


@pytest.fixture(scope="module")
def slurm_run(tmp_path_factory):
    """The tiny capture's whole default target, every job submitted with sbatch."""
    workdir = tmp_path_factory.mktemp("slurm_run")
    state = tmp_path_factory.mktemp("slurm_state")
    write_config(workdir, tiny_config())
    with slurm_cluster(state) as pids:
        cpus = int(re.search(r"CPUs=(\d+)", (state / "slurm.conf").read_text()).group(1))
        start = time.monotonic()
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "snakemake",
                "--snakefile",
                str(ROOT / "Snakefile"),
                "--directory",
                str(workdir),
                "--profile",
                str(ROOT / "profiles/slurm"),
                # This cluster: its partition, no account, no slurmdbd (job states from squeue;
                # slurm.conf keeps finished jobs 600 s), jobs (and group jobs) no wider than its
                # node, and the per-job SLURM logs kept for the checks below.
                "--default-resources",
                "slurm_partition=main",
                "--max-threads",
                str(cpus),
                "--cores",
                str(cpus),
                "--slurm-status-command",
                "squeue",
                "--slurm-init-seconds-before-status-checks",
                "2",
                "--slurm-keep-successful-logs",
                "--retries",
                "0",
                "--latency-wait",
                "10",
            ],
            capture_output=True,
            text=True,
            timeout=2400,
            env={**os.environ, "OMP_NUM_THREADS": "1"},
        )
        seconds = time.monotonic() - start
        squeue = subprocess.run(
            ["squeue", "--states=all", "--noheader", "--format=%i|%j|%T|%M|%C|%m"], capture_output=True, text=True
        ).stdout
    assert_stopped(pids)
    assert result.returncode == 0, result.stderr[-6000:]
    print(f"\nSLURM run: {seconds:.0f} s\nsqueue (job id|name|state|time|cpus|memory):\n{squeue}")
    return {
        "workdir": workdir,
        "state": state,
        "log": result.stdout + result.stderr,
        "seconds": seconds,
        "squeue": squeue,
    }


def jobs_in(text: str) -> set:
    """(rule, wildcards) of every job a Snakemake log shows starting (inside a SLURM job, the
    members of a group job show as local rules)."""
    jobs = set()
    for block in re.split(r"\n(?=\s*\[\w{3} \w{3} +\d+ [\d:]+ \d{4}\]\n)", text):
        rule = re.search(r"^\s*(?:local)?(?:rule|checkpoint) (\w+):$", block, re.M)
        if rule:
            wildcards = re.search(r"^\s*wildcards: (.*)$", block, re.M)
            jobs.add((rule.group(1), wildcards.group(1) if wildcards else ""))
    return jobs


def test_every_job_went_through_sbatch(slurm_run):
    workdir, log = slurm_run["workdir"], slurm_run["log"]
    submitted = dict(re.findall(r"has been submitted with SLURM jobid (\d+) \(log: (\S+)\)", log))
    assert submitted, log[-3000:]
    # SLURM's own record: every submitted job completed, and only those ran on the cluster.
    records = [
        dict(field.split("=", 1) for field in line.split() if "=" in field)
        for line in (slurm_run["state"] / "jobcomp.log").read_text().splitlines()
    ]
    assert {r["JobId"] for r in records} == set(submitted)
    assert {r["JobState"] for r in records} == {"COMPLETED"}
    assert len({r["Name"] for r in records}) == 1  # one workflow run's name
    # Every job Snakemake started ran inside one of those SLURM jobs (a group job runs several).
    in_slurm = set()
    for path in submitted.values():
        in_slurm |= jobs_in(Path(path).read_text())
    planned = jobs_in(log) - {("all", "")}  # the target rule runs in the main process
    assert planned and in_slurm == planned
    rules = {rule for rule, _ in planned}
    assert {
        "demo_capture",
        "scene_colmap",
        "scene_tsdf",
        "scene_mesh",
        "view_frames",
        "keypoints_2d",
        "register_views",
        "fit_body",
        "align_contact",
        "qc",
        "dataset_stats",
    } <= rules
    benchmarks = list((workdir / "benchmarks").rglob("*.tsv"))
    assert len(benchmarks) == len(planned)  # each job of the plan ran once, and ran in SLURM
    # Short rules of a sequence went as group jobs: fewer submissions than jobs.
    assert len(submitted) < len(planned)


def _same(a, b, where: str) -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            if "seconds" not in key and key != "elapsed_s":
                _same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-6, abs=1e-9), where
    else:
        assert a == b, where


# COLMAP's multi-threaded matching and triangulation do not give bit-identical sparse models
# from run to run (the two runs' points3D.bin differ), so what is computed from the scene's
# sparse model is compared within tolerances: about three times what two runs differed by here
# (cameras 2.8 mm, body joints 1.2 cm).
AFTER_COLMAP = (
    "scene/sparse",
    "scene/colmap.json",
    "scene/eval.json",
    "registration",
    "cameras",
    "sync",
    "keypoints3d",
    "body",
    "fit.json",
    "contact",
    "eval",
    "sim/",
    "qc/",
    "dataset/",
)


def _close_cameras_and_body(local: Path, cluster: Path) -> None:
    for view in ("v1", "v2"):
        a = np.load(local / f"demo/seq0/{view}/cameras_aligned.npz")["c2w"]
        b = np.load(cluster / f"demo/seq0/{view}/cameras_aligned.npz")["c2w"]
        assert np.abs(a[:, :3, 3] - b[:, :3, 3]).max() < 0.01, view
        assert np.abs(a[:, :3, :3] - b[:, :3, :3]).max() < 0.005, view
    a, b = (np.load(root / "demo/seq0/body_aligned.npz")["joints"] for root in (local, cluster))
    assert np.linalg.norm(a - b, axis=-1).max() < 0.05


def test_outputs_equal_the_local_run(slurm_run, demo_run):
    local, cluster = demo_run / "results", slurm_run["workdir"] / "results"
    files = sorted(p.relative_to(local) for p in local.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(cluster) for p in cluster.rglob("*") if p.is_file())
    compared = 0
    for name in files:
        if any(part in str(name) for part in AFTER_COLMAP):
            continue
        a, b = local / name, cluster / name
        if name.suffix == ".npz":
            with np.load(a, allow_pickle=False) as x, np.load(b, allow_pickle=False) as y:
                assert x.files == y.files, name
                for key in x.files:
                    if x[key].dtype.kind in "fc":
                        np.testing.assert_allclose(y[key], x[key], rtol=1e-6, atol=1e-9, err_msg=f"{name}:{key}")
                    else:
                        np.testing.assert_array_equal(y[key], x[key], err_msg=f"{name}:{key}")
            compared += 1
        elif name.suffix == ".json":
            _same(json.loads(a.read_text()), json.loads(b.read_text()), str(name))
            compared += 1
        elif name.suffix in (".ply", ".bin", ".tsv", ".xml", ".obj", ".urdf"):
            assert a.read_bytes() == b.read_bytes(), name
            compared += 1
    assert compared > 10
    _close_cameras_and_body(local, cluster)
    local_s = float((demo_run / "run_seconds.txt").read_text())
    print(f"\nlocal run (--cores 2): {local_s:.0f} s; SLURM run: {slurm_run['seconds']:.0f} s")


def test_profile_asks_a_gpu_for_a_cuda_fit_and_cpus_are_threads(tmp_path):
    config = tiny_config()
    config["fit"]["device"] = "cuda"
    write_config(tmp_path, config)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "snakemake",
            "--snakefile",
            str(ROOT / "Snakefile"),
            "--directory",
            str(tmp_path),
            "--profile",
            str(ROOT / "profiles/slurm"),
            "-n",
            "--forceall",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    text = result.stdout + result.stderr
    blocks = {m.group(1): m.group(0) for m in re.finditer(r"rule (\w+):\n(?:    .*\n)+", text)}
    assert re.search(r"gpu=1\b", blocks["fit_body"]) and re.search(r"gpu=0\b", blocks["fit_body"]) is None
    assert "gpu=1" not in blocks["scene_colmap"]
    assert "cpus_per_task" not in text  # the executor gives each job its rule's threads
    assert "slurm_partition=YOUR_PARTITION" in blocks["scene_colmap"]
