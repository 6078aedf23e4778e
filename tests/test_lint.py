"""`snakemake --lint` is clean and a dry run plans the whole default DAG."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _snakemake(*args):
    return subprocess.run([sys.executable, "-m", "snakemake", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)


def test_lint_is_clean():
    result = _snakemake("--lint")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Lints for" not in result.stdout + result.stderr


def test_dry_run_plans_every_stage():
    result = _snakemake("-n", "--directory", str(ROOT), "--forceall", "--quiet", "rules")
    assert result.returncode == 0, result.stderr
    for rule in ("demo_capture", "scene_frames", "scene_colmap", "scene_tsdf", "scene_mesh", "scene_eval"):
        assert rule in result.stdout + result.stderr
