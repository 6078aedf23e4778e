"""Per-rule time and memory of workflow runs, and each whole run's wall time, side by side.

  ./run python bench/rules.py [RUN ...]

Each RUN (default: this checkout) is a folder where the workflow has run (``snakemake --cores 2
--forceall``); it only reads their files: its ``benchmarks/`` give each job's wall seconds, CPU
seconds and peak resident memory (Snakemake's benchmark: files), its newest
``.snakemake/log/*.snakemake.log`` when each job started and finished, its ``logs/`` each job's
log lines. Printed: a row per job, the runs side by side (to compare two versions, name the
folders of two checkouts that have each run it); each run's wall time (first job's start to
the last one's end) and the peak of the summed peak PSS of the jobs running at once, an upper
bound on the run's peak memory; and for each job over 10 s the longest time its log went
without a line.
"""

from __future__ import annotations

import argparse
import csv
import re
from datetime import datetime
from pathlib import Path

from _common import ROOT, print_table


def benchmarks(folder: Path) -> dict[str, dict[str, float]]:
    """Job (benchmark file without .tsv) -> wall s, CPU s, peak resident and proportional MiB."""
    jobs = {}
    for path in sorted((folder / "benchmarks").rglob("*.tsv")):
        with path.open() as handle:
            record = next(csv.DictReader(handle, delimiter="\t"))
        number = {
            key: float(record[key]) if record[key] not in ("-", "NA") else float("nan")
            for key in ("s", "cpu_time", "max_rss", "max_pss")
        }
        jobs[str(path.relative_to(folder / "benchmarks").with_suffix(""))] = number
    return jobs


def timeline(folder: Path) -> list[tuple[str, datetime, datetime]]:
    """(benchmark name, start, end) of each finished job in the newest Snakemake log of a run."""
    # The newest log of a run that ran jobs and logged them (a dry run, e.g. a test's, writes one
    # too; a run with --quiet rules, as the bench scripts' run_workflow, logs no job's benchmark)
    logs = [
        log
        for log in sorted((folder / ".snakemake/log").glob("*.snakemake.log"))
        if "Finished jobid" in log.read_text() and "benchmark: benchmarks/" in log.read_text()
    ]
    if not logs:
        return []
    stamp, started, spans, benchmark, jobid = None, {}, [], None, None
    for line in logs[-1].read_text().splitlines():
        if m := re.match(r"\[(\w{3} \w{3} +\d+ [\d:]+ \d{4})\]", line):
            stamp = datetime.strptime(m.group(1), "%a %b %d %H:%M:%S %Y")
        elif m := re.match(r"\s+jobid: (\d+)", line):
            jobid = m.group(1)
        elif m := re.match(r"\s+benchmark: benchmarks/(.*)\.tsv", line):
            benchmark = m.group(1)
            started[jobid] = (benchmark, stamp)
        elif (m := re.match(r"Finished jobid: (\d+)", line)) and m.group(1) in started:
            name, start = started.pop(m.group(1))
            spans.append((name, start, stamp))
    return spans


def peak_memory_mib(spans, jobs) -> float:
    """The largest sum of peak proportional memory (PSS: a page shared by a job's processes counted
    once) over the jobs running at the same time."""
    events = sorted({t for _, a, b in spans for t in (a, b)})
    best = 0.0
    for t in events:
        running = [jobs.get(name, {}).get("max_pss", 0.0) for name, a, b in spans if a <= t < b]
        best = max(best, sum(running))
    return best


def _line_time(line: str) -> datetime | None:
    """When a log line was written: Python logging's ``2026-12-15 15:32:48,236`` or glog's
    (COLMAP) ``I20261215 15:32:48.236961``; None for a line without a time."""
    if m := re.match(r"(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d)", line):
        return datetime.strptime(m.group(1), "%Y-%m-%d %H:%M:%S")
    if m := re.match(r"[IWEF](\d{8} \d\d:\d\d:\d\d)\.\d+ ", line):
        return datetime.strptime(m.group(1), "%Y%m%d %H:%M:%S")
    return None


def longest_silence_s(folder: Path, spans) -> dict[str, float]:
    """Job -> the longest time its log went without a line (from the job's start to its end,
    Snakemake's timeline): what a user watching the log waits without news. Only timestamped
    lines count (:func:`_line_time`; not tqdm's bars or MeshLab's percentages, which carry none)."""
    gaps = {}
    for name, start, end in spans:
        path = folder / "logs" / f"{name}.log"
        stamps = [start, end]
        if path.is_file():
            for line in path.read_text(errors="replace").replace("\r", "\n").splitlines():
                if stamp := _line_time(line):
                    stamps.append(stamp)
        stamps = sorted(t for t in stamps if start <= t <= end)
        gaps[name] = max((b - a).total_seconds() for a, b in zip(stamps, stamps[1:]))
    return gaps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", type=Path, nargs="*", default=[ROOT], help="folders of workflow runs")
    args = parser.parse_args()
    names = [folder.resolve().name for folder in args.runs]
    labels = names if len(set(names)) == len(names) else [str(folder) for folder in args.runs]
    runs = dict(zip(labels, args.runs))
    jobs = {label: benchmarks(folder) for label, folder in runs.items()}
    names = sorted(set().union(*jobs.values()), key=lambda n: -max(j.get(n, {}).get("s", 0) for j in jobs.values()))
    header = ("job", *(f"{label} {what}" for label in runs for what in ("s", "cpu s", "RSS", "PSS")))
    rows = [
        (
            name,
            *(
                jobs[label].get(name, {}).get(key, float("nan"))
                for label in runs
                for key in ("s", "cpu_time", "max_rss", "max_pss")
            ),
        )
        for name in names
    ]
    print_table(
        "Per job: wall s, CPU s, peak RSS and PSS MiB (benchmarks/; RSS counts a page shared by processes in each)",
        header,
        rows,
    )
    summary = []
    for label, folder in runs.items():
        spans = timeline(folder)
        if spans:
            wall = (max(b for _, _, b in spans) - min(a for _, a, _ in spans)).total_seconds()
            summary.append(
                (
                    label,
                    str(folder),
                    wall,
                    sum(j["cpu_time"] for j in jobs[label].values()),
                    peak_memory_mib(spans, jobs[label]),
                )
            )
    silent = {label: longest_silence_s(folder, timeline(folder)) for label, folder in runs.items()}
    print_table(
        "Longest time a job's log went without a timestamped line (s), jobs over 10 s",
        ("job", *(f"{label} job s" for label in runs), *(f"{label} silent s" for label in runs)),
        [
            (
                name,
                *(jobs[label].get(name, {}).get("s", float("nan")) for label in runs),
                *(silent[label].get(name, float("nan")) for label in runs),
            )
            for name in names
            if max(jobs[label].get(name, {}).get("s", 0) for label in runs) > 10
        ],
    )
    if summary:
        print_table(
            "Whole run (newest .snakemake/log with its jobs): wall s, CPU s of all jobs, peak of the jobs' summed "
            "peak PSS (MiB)",
            ("run", "folder", "wall s", "cpu s", "peak MiB"),
            summary,
        )
    else:
        print("\nno run's .snakemake/log names its jobs: no whole-run figures")


if __name__ == "__main__":
    main()
