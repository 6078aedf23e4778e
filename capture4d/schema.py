"""JSON-schema validation with one clear message per problem."""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from .io import InputError

SCHEMA_DIR = Path(__file__).resolve().parents[1] / "schemas"


@cache
def load_schema(name: str) -> dict:
    return yaml.safe_load((SCHEMA_DIR / name).read_text())


def _field(error: jsonschema.ValidationError) -> str:
    path = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in error.absolute_path).lstrip(".")
    return path or "(top level)"


def validate(document: Any, schema: dict, where: str) -> None:
    """Raise :class:`InputError` naming ``where`` and the offending field."""
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(
        validator.iter_errors(document), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path)))
    )
    if errors:
        best = jsonschema.exceptions.best_match(errors)
        err = InputError(f"{where}, field {_field(best)!r}: {best.message}")
        err.field = tuple(best.absolute_path)  # for callers that name where the value came from
        raise err
