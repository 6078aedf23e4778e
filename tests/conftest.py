"""Fixtures shared by the tests, and the marked tests that plain ``pytest`` leaves out.

Plain ``pytest`` runs the unit tests. The marked ones (``workflow``: the real ``snakemake`` command
on a tiny generated capture; ``slurm``: a one-node SLURM cluster; ``browser``: headless Chromium;
``container``: an image built with podman) run with ``--all``, as ``./run pytest --all`` and CI do.
"""

import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from capture4d.config import fill_defaults
from capture4d.schema import load_schema

ROOT = Path(__file__).resolve().parents[1]
MARKED = ("workflow", "slurm", "browser", "container")


def pytest_addoption(parser):
    parser.addoption("--all", action="store_true", help=f"also run the marked tests ({', '.join(MARKED)})")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--all"):
        return
    for item in items:
        marks = [name for name in MARKED if name in item.keywords]
        if marks:
            item.add_marker(pytest.mark.skip(reason=f"marked {', '.join(marks)}: run with --all"))


def tiny_config() -> dict:
    """The tiny capture of ``.test/config.yaml``, merged over ``config.yaml`` as Snakemake merges them,
    every other key at its default (so that a test can change any of them)."""
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    for key, value in yaml.safe_load((ROOT / ".test" / "config.yaml").read_text()).items():
        config[key] = _merged(config.get(key), value)
    schema = load_schema("config.schema.yaml")
    fill_defaults(config, schema, schema)
    return config


def _merged(base, value):
    if isinstance(base, dict) and isinstance(value, dict):
        return {**base, **{key: _merged(base.get(key), item) for key, item in value.items()}}
    return value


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
