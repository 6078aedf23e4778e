"""Dataset statistics over the sheet's sequences, after the paper's Figure 3 (a-d).

- Camera trajectory length: each phone's path (both phones of every sequence count).
- Human trajectory length: the pelvis path of each sequence.
- Scene floor area: height-map cells whose top surface lies at floor level (within
  ``FLOOR_TOLERANCE_M`` of the floor), times the cell area; one value per scene. Floor
  under furniture is not seen from above and does not count.
- Sequence duration: synchronised frames over frame rate.
Trajectories are measured between positions ``PATH_SAMPLE_S`` apart (see metrics).
"""

from __future__ import annotations

import csv
from pathlib import Path

from ..io import atomic_path
from . import figures
from .metrics import FLOOR_TOLERANCE_M, PATH_SAMPLE_S

FAILED_REASON = "marked failed in the sheet"  # the sheet has a failed flag but no reason column
CAMERA = "camera trajectory length (m)"
HUMAN = "human trajectory length (m)"
FLOOR = "scene floor area (m²)"
DURATION = "sequence duration (s)"


def _summary(values: list[float]) -> dict:
    if not values:
        return {"count": 0}
    return {
        "count": len(values),
        "min": min(values),
        "max": max(values),
        "mean": sum(values) / len(values),
        "total": sum(values),
    }


def dataset_statistics(
    qcs: dict[tuple[str, str], dict], floor_areas: dict[str, float], failed: list[tuple[str, str, str]]
) -> dict:
    """Statistics from each finished sequence's QC report (keyed by (scene, sequence)), each scene's
    floor area, and the failed sequences as (scene, sequence, reason): the sheet's and the workflow's."""
    sequences, warned = [], []
    for (scene, sequence), qc in qcs.items():
        warnings = [name for name, c in qc["checks"].items() if c["flag"] == "warn"]
        lengths = qc["trajectory_length_m"]
        sequences.append(
            {
                "scene": scene,
                "sequence": sequence,
                "status": qc["status"],
                "duration_s": qc["duration_s"],
                "camera_m": lengths["cameras"],
                "human_m": lengths["human"],
                "floor_area_m2": floor_areas[scene],
                "warnings": warnings,
            }
        )
        if warnings:
            warned.append({"scene": scene, "sequence": sequence, "checks": warnings})
    values = {
        CAMERA: [length for s in sequences for length in s["camera_m"].values()],
        HUMAN: [s["human_m"] for s in sequences],
        FLOOR: [floor_areas[scene] for scene in sorted({s["scene"] for s in sequences})],
        DURATION: [s["duration_s"] for s in sequences],
    }
    return {
        "sequences": len(sequences),
        "scenes": len(values[FLOOR]),
        "quantities": {name: {"values": v, **_summary(v)} for name, v in values.items()},
        "definitions": {
            "trajectory_sample_s": PATH_SAMPLE_S,
            "floor_tolerance_m": FLOOR_TOLERANCE_M,
            "floor_area": "height-map cells within floor_tolerance_m of the floor level, times the "
            "cell area (floor seen from above; not under furniture)",
        },
        "per_sequence": sequences,
        "failed": [{"scene": scene, "sequence": sequence, "reason": reason} for scene, sequence, reason in failed],
        "warned": warned,
    }


def plot_figure3(path, stats: dict) -> None:
    figures.histograms(path, {name: q["values"] for name, q in stats["quantities"].items()})


def sequence_table(stats: dict, views: tuple[str, ...]) -> tuple[list[str], list[list]]:
    """Columns and rows: every processed sequence, then the failed ones."""
    columns = [
        "scene",
        "sequence",
        "status",
        "duration_s",
        *(f"camera_{v}_m" for v in views),
        "human_m",
        "floor_area_m2",
        "notes",
    ]
    rows = [
        [
            s["scene"],
            s["sequence"],
            s["status"],
            s["duration_s"],
            *(s["camera_m"][v] for v in views),
            s["human_m"],
            s["floor_area_m2"],
            "warn: " + ", ".join(s["warnings"]) if s["warnings"] else "",
        ]
        for s in stats["per_sequence"]
    ]
    rows += [
        [f["scene"], f["sequence"], "failed", *[""] * (len(columns) - 4), f"failed: {f['reason']}"]
        for f in stats["failed"]
    ]
    return columns, rows


def write_tsv(path: str | Path, columns: list[str], rows: list[list]) -> None:
    """A tab-separated table; numbers to three decimals."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as handle:
        writer = csv.writer(handle, delimiter="\t", lineterminator="\n")
        writer.writerow(columns)
        writer.writerows([f"{v:.3f}" if isinstance(v, float) else v for v in row] for row in rows)
