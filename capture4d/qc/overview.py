"""Self-contained HTML pages: a sequence's overview (figures embedded as base64 PNG) and tables."""

from __future__ import annotations

import base64
import html
from pathlib import Path


STYLE = (
    "body{font-family:sans-serif;margin:2em;max-width:1400px}table{border-collapse:collapse;margin:1em 0}"
    "td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}th{background:#eee}"
    ".warn{background:#fdd}.pass{background:#dfd}img{max-width:100%}figure{margin:1.5em 0}"
)


def _format(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return ", ".join(_format(v) for v in value)
    return str(value)


def key_numbers(qc: dict, contact: dict, replay: dict, evaluation: dict | None = None) -> list[tuple[str, str, str]]:
    """(section, quantity, value) rows: QC checks, trajectories, contact alignment, replay, evaluation."""
    rows = [
        (
            "QC check",
            name,
            f"{_format(c['value'])} ({c['rule'].replace('_', ' ')} {_format(c['threshold'])}): {c['flag']}",
        )
        for name, c in qc["checks"].items()
    ]
    lengths = qc["trajectory_length_m"]
    rows += [
        ("trajectory", "duration (s)", _format(qc["duration_s"])),
        ("trajectory", "human (pelvis) length (m)", _format(lengths["human"])),
    ]
    rows += [
        ("trajectory", f"camera {view} length (m)", _format(length)) for view, length in lengths["cameras"].items()
    ]
    rows += [
        ("contact alignment", key, _format(contact[key]))
        for key in ("status", "residual_before_m", "residual_after_m", "yaw_deg")
        if key in contact
    ]
    return rows + _replay_rows(replay) + (_evaluation_rows(evaluation) if evaluation else [])


def _replay_rows(replay: dict) -> list[tuple[str, str, str]]:
    rows = [
        ("simulation replay", f"penetration {stat} (m)", _format(replay["penetration_m"][stat]))
        for stat in ("median", "p95", "max")
    ]
    rows += [
        ("simulation replay", "foot contact ratio (left, right)", _format(replay["foot_contact_ratio"])),
        ("simulation replay", "foot sliding (mm)", _format(replay["foot_sliding_mm"])),
        ("simulation replay", "tracking reward, perturbed (median)", _format(replay["tracking_perturbed"]["median"])),
    ]
    return rows + [
        ("simulation replay", f"skill {s['skill']} frames {s['start']}-{s['end']} (mean reward)", _format(s["mean"]))
        for s in replay["skills"]
    ]


def _evaluation_rows(evaluation: dict) -> list[tuple[str, str, str]]:
    rows = [
        ("evaluation", key, _format(value))
        for key, value in evaluation.items()
        if isinstance(value, (int, float)) and not isinstance(value, bool)
    ]
    monocular = evaluation.get("monocular")
    if monocular:  # the paper's comparison: two phones against the monocular baseline on one
        rows += [
            (
                f"two-view vs monocular ({monocular['view']})",
                row["metric"],
                f"{_format(row['two_view'])} vs {_format(row['monocular'])}",
            )
            for row in monocular["table"]
        ]
    for view, d in evaluation.get("keypoints_2d", {}).items():
        groups = ", ".join(f"{g} {_format(e['median_px'])}/{_format(e['p90_px'])}" for g, e in d["groups"].items())
        rows += [
            (
                f"2D keypoints vs truth ({d['backend']})",
                f"{view} detection rate, median / p90 (px)",
                f"{_format(d['detection_rate'])}, {_format(d['median_px'])} / {_format(d['p90_px'])}",
            ),
            (f"2D keypoints vs truth ({d['backend']})", f"{view} per joint group, median/p90 (px)", groups),
        ]
    return rows


def table_html(columns: list[str], rows: list[list] | list[tuple]) -> str:
    """An HTML table; cells that end in 'pass' or 'warn', or start with 'warn' or 'failed', are coloured."""

    def cell(value):
        text = _format(value)
        tone = (
            "warn"
            if text.endswith("warn") or text.startswith(("warn", "failed"))
            else "pass"
            if text.endswith("pass")
            else ""
        )
        return f"<td class='{tone}'>{html.escape(text)}</td>" if tone else f"<td>{html.escape(text)}</td>"

    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(cell(v) for v in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def page_html(title: str, body: str) -> str:
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{STYLE}</style></head><body><h1>{html.escape(title)}</h1>{body}</body></html>\n"
    )


def overview_html(
    title: str,
    status: str,
    rows: list[tuple[str, str, str]],
    figure_paths: dict[str, str | Path],
    captions: dict[str, str],
) -> str:
    """The overview page: overall status, the key numbers, then every figure with its caption."""
    parts = [f"<p>QC status: <b>{html.escape(status)}</b></p>", table_html(["section", "quantity", "value"], rows)]
    for name, path in figure_paths.items():
        data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
        parts.append(
            f"<figure><img alt='{html.escape(name)}' src='data:image/png;base64,{data}'>"
            f"<figcaption>{html.escape(captions[name])}</figcaption></figure>"
        )
    return page_html(title, "".join(parts))
