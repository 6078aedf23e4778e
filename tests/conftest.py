"""Fixtures shared by the workflow tests: the real ``snakemake`` command on a tiny generated capture."""

import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


def tiny_config() -> dict:
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    config["demo"].update(scan_frames=24, duration_s=0.5)
    config["keypoints"]["backend"] = "simulated"  # the demo's default is BlazePose; the tests stay controlled
    config["scene"]["colmap"]["max_features"] = 2048
    config["register"].update(samples=8, min_inliers=15)
    config["fit"].update(iterations_stage_a=20, iterations_stage_b=60)
    config["scene"]["tsdf"].update(voxel_m=0.03, sdf_trunc_m=0.09)
    config["scene"]["mesh"]["target_faces"] = 20000
    config["scene"]["eval"]["samples"] = 20000
    return config


def snakemake(
    workdir: Path, *args: str, timeout: int = 1200, snakefile: Path = ROOT / "Snakefile"
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "snakemake",
            "--snakefile",
            str(snakefile),
            "--directory",
            str(workdir),
            "--cores",
            "2",
            *args,
        ],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def write_config(workdir: Path, config: dict) -> None:
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "config.yaml").write_text(yaml.safe_dump(config))


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory):
    """The whole demo on the tiny capture, once per test session: the workflow and fault tests read
    it, and the SLURM test compares its own run with it (and its time, in run_seconds.txt)."""
    workdir = tmp_path_factory.mktemp("demo_run")
    write_config(workdir, tiny_config())
    start = time.monotonic()
    result = snakemake(workdir)
    assert result.returncode == 0, result.stderr[-5000:]
    (workdir / "run_seconds.txt").write_text(f"{time.monotonic() - start:.1f}\n")
    return workdir
