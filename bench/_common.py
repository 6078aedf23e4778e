"""Helpers shared by the benchmark scripts: running the workflow and reading its benchmark files."""

from __future__ import annotations

import csv
import numbers
import subprocess
import sys
from pathlib import Path

import yaml

from capture4d.config import check_config

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"


def checkout_config(path: Path = ROOT / "config.yaml") -> dict:
    """A configuration as the workflow reads it: ``path`` (this checkout's config.yaml by default)
    with the schema's defaults filled in, validated. Build a rule's settings from it with
    ``capture4d.settings.from_config``."""
    return check_config(yaml.safe_load(path.read_text()), str(path))


def run_workflow(targets: list[str], force: bool, extra: list[str] = ()) -> None:
    command = [sys.executable, "-m", "snakemake", "--cores", "2", *extra, *targets, "--quiet", "rules"]
    if force:
        command.append("--forceall")
    subprocess.run(command, cwd=ROOT, check=True)


def rule_benchmarks(folder: Path) -> list[tuple[str, float, float]]:
    """(rule, wall seconds, peak resident MiB) from Snakemake's benchmark: files."""
    rows = []
    for path in sorted(folder.rglob("*.tsv")):
        with path.open() as handle:
            record = next(csv.DictReader(handle, delimiter="\t"))
        name = str(path.relative_to(folder).with_suffix(""))
        max_rss = record["max_rss"]
        rows.append((name, float(record["s"]), float(max_rss) if max_rss not in ("-", "NA") else float("nan")))
    return rows


def print_table(title: str, header: tuple[str, ...], rows: list[tuple]) -> None:
    print(f"\n{title}")
    widths = [max(len(str(h)), *(len(_fmt(r[i])) for r in rows)) for i, h in enumerate(header)]
    print("  ".join(str(h).ljust(w) for h, w in zip(header, widths)))
    for row in rows:
        print("  ".join(_fmt(v).ljust(w) for v, w in zip(row, widths)))


def _fmt(value) -> str:
    if isinstance(value, numbers.Real) and not isinstance(value, numbers.Integral):  # numpy's float32 too
        return f"{value:.4g}"
    return str(value)
