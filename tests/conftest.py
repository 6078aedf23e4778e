"""Fixtures shared by test modules."""
import time

import pytest


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory):
    """The tiny generated capture run end to end on this machine (--cores 2), once per session:
    the workflow tests read it and the SLURM test compares its own run with it (and its time,
    in run_seconds.txt)."""
    from test_workflow import snakemake, tiny_config, write_config

    workdir = tmp_path_factory.mktemp("demo_run")
    write_config(workdir, tiny_config())
    start = time.monotonic()
    result = snakemake(workdir)
    assert result.returncode == 0, result.stderr[-5000:]
    (workdir / "run_seconds.txt").write_text(f"{time.monotonic() - start:.1f}\n")
    return workdir
