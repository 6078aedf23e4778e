"""`snakemake --lint` is clean, a dry run plans the whole default DAG, and the package and
scripts pass ruff (pyproject.toml's rules), the repository is as `ruff format` writes it, mypy, and the length limit on functions."""

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CODE = ("capture4d", "scripts")
MAX_FUNCTION_LINES = 60


def _snakemake(*args):
    return subprocess.run(
        [sys.executable, "-m", "snakemake", *args], cwd=ROOT, capture_output=True, text=True, timeout=300
    )


def test_lint_is_clean():
    result = _snakemake("--lint")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Lints for" not in result.stdout + result.stderr


def test_dry_run_plans_every_stage():
    """A dry run on a fresh checkout plans every rule of rules/*.smk: the default target and the
    monocular baseline's. view_ingest is the one that waits: it reads a SpectacularAI recording,
    which the demo writes only with demo.phone_format spectacular, and whether a phone's folder
    holds one is known once demo_capture has run."""
    result = _snakemake("-n", "--directory", str(ROOT), "--forceall", "--quiet", "rules", "--", "all", "mono_all")
    assert result.returncode == 0, result.stderr
    planned = set(re.findall(r"^(\w+)\s+\d+$", result.stdout + result.stderr, re.M))
    rules = set(
        re.findall(
            r"^\s*(?:rule|checkpoint) (\w+):", "".join(p.read_text() for p in (ROOT / "rules").glob("*.smk")), re.M
        )
    )
    assert rules - planned == {"view_ingest"}, sorted(rules - planned)


def test_ruff_finds_nothing():
    result = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "--no-cache", *CODE],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_format_changes_nothing():
    result = subprocess.run(
        [sys.executable, "-m", "ruff", "format", "--check", "--no-cache", "."],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_finds_nothing():
    result = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr


def test_no_function_is_longer_than_60_lines():
    long = []
    for path in sorted(p for folder in CODE for p in (ROOT / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = node.end_lineno - node.lineno + 1
                name = f"{path.relative_to(ROOT)}::{node.name}"
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{name} ({lines} lines)")
    assert not long, long
