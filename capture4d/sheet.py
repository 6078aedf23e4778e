"""The sequence sheet (``sequences.tsv``) and the contact markers (``markers.tsv``).

Cells are converted from text to typed values and then checked against the JSON
schemas in ``schemas/``. Every error names the file, the row (with its scene and
sequence) and the field.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

from .io import InputError, atomic_path
from .schema import load_schema, validate

SEQUENCE_COLUMNS = ("scene", "sequence", "indoor", "v1_start", "v2_start", "failed", "contacts", "skills")
MARKER_COLUMNS = ("scene", "id", "x", "y", "z")
_TRUE, _FALSE = {"true", "yes", "1"}, {"false", "no", "0", ""}


def _bool(text: str) -> bool:
    value = text.strip().lower()
    if value in _TRUE:
        return True
    if value in _FALSE:
        return False
    raise ValueError(f"expected true or false, got {text!r}")


def _optional_int(text: str) -> int | None:
    text = text.strip()
    if not text:
        return None
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"expected a whole frame index or empty, got {text!r}") from None


def _json_list(text: str) -> list:
    text = text.strip()
    if not text:
        return []
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"not valid JSON ({err.msg} at character {err.pos})") from None


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"expected a number, got {text!r}") from None


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"expected a whole number, got {text!r}") from None


_SEQUENCE_TYPES = {
    "scene": str.strip,
    "sequence": str.strip,
    "indoor": _bool,
    "v1_start": _optional_int,
    "v2_start": _optional_int,
    "failed": _bool,
    "contacts": _json_list,
    "skills": _json_list,
}
_MARKER_TYPES = {"scene": str.strip, "id": _int, "x": _number, "y": _number, "z": _number}


def _read_table(
    path: Path, columns: tuple[str, ...], types: dict, schema_name: str, label=lambda row: ""
) -> list[tuple[str, dict[str, Any]]]:
    """(where, row) per data line; ``where`` is 'file, line N' for later messages."""
    try:
        text = path.read_text(encoding="utf-8-sig")  # a spreadsheet's byte-order mark is not part of the header
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except UnicodeDecodeError as err:
        raise InputError(f"{path}: not UTF-8 text ({err.reason} at byte {err.start})") from None
    reader = csv.DictReader(io.StringIO(text), delimiter="\t")
    header = reader.fieldnames or []
    missing = [c for c in columns if c not in header]
    if missing:
        raise InputError(f"{path}: missing columns {missing} (the header has {header})")
    schema = load_schema(schema_name)
    rows = []
    for number, raw in enumerate(reader, start=2):  # line 1 is the header
        where = f"{path}, line {number}"
        if raw.get(None):
            raise InputError(f"{where}: more cells than columns")
        row = {}
        for column in columns:
            cell = raw.get(column)
            if cell is None:
                raise InputError(f"{where}{label(raw)}, field {column!r}: missing cell")
            try:
                row[column] = types[column](cell)
            except ValueError as err:
                raise InputError(f"{where}{label(raw)}, field {column!r}: {err}") from None
        validate(row, schema, f"{where}{label(row)}")
        rows.append((where, row))
    return rows


def _sequence_label(row) -> str:
    return f" (scene {str(row.get('scene', '')).strip()!r}, sequence {str(row.get('sequence', '')).strip()!r})"


def _contact(item) -> dict[str, Any]:
    """A validated contact in the one form the stages read: frame, marker or point, foot."""
    if isinstance(item, dict):
        return {
            "frame": item["frame"],
            "marker": item.get("marker"),
            "point": item.get("point"),
            "foot": item.get("foot", "both"),
        }
    frame, target, *foot = item
    marker = target if isinstance(target, int) else None
    return {
        "frame": frame,
        "marker": marker,
        "point": None if marker is not None else target,
        "foot": foot[0] if foot else "both",
    }


def read_sequences(path: str | Path) -> list[dict[str, Any]]:
    """All rows of the sequence sheet, typed and validated (each contact as a dict, ``_contact``); a sheet
    without rows is an error."""
    path = Path(path)
    rows = _read_table(path, SEQUENCE_COLUMNS, _SEQUENCE_TYPES, "sequences.schema.yaml", _sequence_label)
    if not rows:
        raise InputError(f"{path}: the sheet has a header but no sequences")
    seen = set()
    for where, row in rows:
        key = (row["scene"], row["sequence"])
        if key in seen:
            raise InputError(f"{where}{_sequence_label(row)}: the sequence appears twice")
        seen.add(key)
        row["contacts"] = [_contact(item) for item in row["contacts"]]
        for i, (start, end, skill) in enumerate(row["skills"]):
            if end < start:
                raise InputError(
                    f"{where}{_sequence_label(row)}, field 'skills[{i}]': {skill} segment ends "
                    f"(frame {end}) before it starts (frame {start})"
                )
    return [row for _, row in rows]


def rows_by_sequence(rows: list[dict[str, Any]]) -> dict[tuple[str, str], dict[str, Any]]:
    """The sheet's rows (``read_sequences``) by (scene, sequence)."""
    return {(row["scene"], row["sequence"]): row for row in rows}


def sequence_row(
    rows: dict[tuple[str, str], dict[str, Any]], path: str | Path, scene: str, sequence: str
) -> dict[str, Any]:
    """The row of ``scene``/``sequence`` among the sheet's ``rows_by_sequence`` (read from ``path``)."""
    try:
        return rows[(scene, sequence)]
    except KeyError:
        raise InputError(f"{path}: no row for scene {scene!r}, sequence {sequence!r}") from None


def read_markers(path: str | Path) -> list[dict[str, Any]]:
    path = Path(path)
    rows = _read_table(
        path,
        MARKER_COLUMNS,
        _MARKER_TYPES,
        "markers.schema.yaml",
        lambda row: f" (scene {str(row.get('scene', '')).strip()!r})",
    )
    seen = set()
    for where, row in rows:
        if (row["scene"], row["id"]) in seen:
            raise InputError(f"{where} (scene {row['scene']!r}), field 'id': marker {row['id']} appears twice")
        seen.add((row["scene"], row["id"]))
    return [row for _, row in rows]


def marker_positions(path: str | Path, scene: str) -> dict:
    """``{marker id: position (3,) array}`` of one scene's rows of a markers table."""
    import numpy as np  # not at the top: the workflow reads this module at parse time

    return {row["id"]: np.array([row["x"], row["y"], row["z"]]) for row in read_markers(path) if row["scene"] == scene}


def _format(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6f}"
    return str(value)


def _write_table(path: Path, columns: tuple[str, ...], rows: list[dict]) -> None:
    lines = ["\t".join(columns)] + ["\t".join(_format(row[c]) for c in columns) for row in rows]
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")


def write_sequences(path: str | Path, rows: list[dict]) -> None:
    _write_table(Path(path), SEQUENCE_COLUMNS, rows)


def write_markers(path: str | Path, rows: list[dict], extra_columns: tuple[str, ...] = ()) -> None:
    """``extra_columns`` (a detector's residuals, say) follow the required ones; readers ignore them."""
    _write_table(Path(path), MARKER_COLUMNS + tuple(extra_columns), rows)


def scene_is_indoor(path: str | Path, scene: str, rows: list[dict[str, Any]] | None = None) -> bool:
    """A scene is indoor when its sequences say so; they must agree. ``rows``: the sheet at ``path``,
    when it has been read already."""
    flags = {row["indoor"] for row in (read_sequences(path) if rows is None else rows) if row["scene"] == scene}
    if not flags:
        raise InputError(f"{path}: no sequence of scene {scene!r}")
    if len(flags) > 1:
        raise InputError(f"{path} (scene {scene!r}), field 'indoor': the scene's sequences disagree")
    return flags.pop()
