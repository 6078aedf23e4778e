"""Workflow configuration: defaults and validation from ``schemas/config.schema.yaml``."""

from __future__ import annotations

import copy
from typing import Any

import yaml

from .io import InputError
from .schema import load_schema, validate


def check_config(config: dict[str, Any], source: str = "config") -> dict[str, Any]:
    """Fill in the schema's defaults (in place) and validate the merged configuration; raise one
    message naming the source and field."""
    schema = load_schema("config.schema.yaml")
    fill_defaults(config, schema, schema)
    validate(config, schema, source)
    tsdf = config["scene"]["tsdf"]
    if tsdf["sdf_trunc_m"] < 2 * tsdf["voxel_m"]:
        err = InputError(
            f"{source}, field 'scene.tsdf.sdf_trunc_m': must be at least twice voxel_m "
            f"({tsdf['sdf_trunc_m']} < 2 x {tsdf['voxel_m']})"
        )
        err.field = ("scene", "tsdf", "sdf_trunc_m")
        raise err
    return config


def fill_defaults(values: dict, schema: dict, root: dict) -> None:
    """Every key of an object that ``values`` lacks and the schema gives a default for, set to a
    copy of it, section by section (a section's default is ``{}``, then filled in turn)."""
    for key, field in schema.get("properties", {}).items():
        field = _resolved(field, root)
        if key not in values and "default" in field:
            values[key] = copy.deepcopy(field["default"])
        if isinstance(values.get(key), dict) and "properties" in field:
            fill_defaults(values[key], field, root)


def _resolved(schema: dict, root: dict) -> dict:
    """A field's schema with its ``$ref`` taken in (the field's own keys win)."""
    if "$ref" not in schema:
        return schema
    return {**root["$defs"][schema["$ref"].rsplit("/", 1)[-1]], **schema}


def typed_overrides(values: Any, schema: dict | None = None, root: dict | None = None) -> Any:
    """``--config`` values with their types. Snakemake reads a nested override such as
    ``--config 'scene={tsdf: {voxel_m: 0.02}}'`` as YAML without types, so every leaf is a
    string: a leaf whose field the schema says is not a string is read again as YAML."""
    root = root or schema or load_schema("config.schema.yaml")
    schema = _resolved(root if schema is None else schema, root)
    if isinstance(values, dict):
        properties = schema.get("properties", {})
        return {key: typed_overrides(value, properties.get(key, {}), root) for key, value in values.items()}
    if isinstance(values, list):
        return [typed_overrides(value, schema.get("items", {}), root) for value in values]
    types = _types(schema, root)
    if isinstance(values, str) and types and "string" not in types:
        try:
            return yaml.safe_load(values)
        except yaml.YAMLError:
            return values
    return values


def _types(schema: dict, root: dict) -> set[str]:
    """The JSON types a field admits, through $ref, anyOf and oneOf."""
    schema = _resolved(schema, root)
    types = schema.get("type", [])
    types = {types} if isinstance(types, str) else set(types)
    for option in schema.get("anyOf", []) + schema.get("oneOf", []):
        types |= _types(option, root)
    return types


def value_source(field: tuple, sources: list[tuple[str, dict]]) -> str | None:
    """The name of the last source (config file or --config) that sets ``field``: the one whose value won."""
    for name, values in reversed(sources):
        node = values
        for key in field:
            if not isinstance(node, (dict, list)) or (isinstance(node, dict) and key not in node):
                break
            if isinstance(node, list) and not (isinstance(key, int) and key < len(node)):
                break
            node = node[key]
        else:
            return name
    return None
