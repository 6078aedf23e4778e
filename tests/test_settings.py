"""The schema is the one source of every configuration key, and each rule's settings dataclass
(capture4d/settings.py) reads its keys with the schema's types; nothing else names a key."""

import dataclasses
import re
import types
import typing
from pathlib import Path

import pytest
import yaml

from capture4d import settings as S
from capture4d.config import check_config
from capture4d.schema import load_schema

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = load_schema("config.schema.yaml")
SETTINGS = [cls for cls in vars(S).values() if isinstance(cls, type) and dataclasses.is_dataclass(cls)]
JSON_TYPES = {bool: "boolean", int: "integer", float: "number", str: "string", list: "array", type(None): "null"}


def _leaves(node: dict, prefix: str = ""):
    for key, field in node.get("properties", {}).items():
        path = f"{prefix}{key}"
        if "properties" in field:
            yield from _leaves(field, f"{path}.")
        else:
            yield path, field


LEAVES = dict(_leaves(SCHEMA))


def _keys(cls) -> dict[str, typing.Any]:
    """The config keys the settings ``cls`` reads, with the field's type."""
    hints = typing.get_type_hints(cls)
    keys = {}
    for field in dataclasses.fields(cls):
        hint = hints[field.name]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            keys.update(_keys(hint))
        else:
            keys[S.key_path(cls, field.name)] = hint
    return keys


def _resolved(field: dict) -> dict:
    if "$ref" in field:
        return {**SCHEMA["$defs"][field["$ref"].rsplit("/", 1)[-1]], **field}
    return field


def _schema_types(field: dict) -> tuple[set[str], set]:
    """The JSON types a field admits and the values of its enums and consts."""
    field = _resolved(field)
    kinds = field.get("type", [])
    kinds = {kinds} if isinstance(kinds, str) else set(kinds)
    values = set(field.get("enum", [])) | ({field["const"]} if "const" in field else set())
    for option in field.get("oneOf", []) + field.get("anyOf", []):
        more_kinds, more_values = _schema_types(option)
        kinds |= more_kinds
        values |= more_values
    return kinds, values


def _hint_types(hint) -> tuple[set[str], set]:
    """The JSON types and literal values a field's annotation admits."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        kinds, values = set(), set()
        for arg in typing.get_args(hint):
            more_kinds, more_values = _hint_types(arg)
            kinds |= more_kinds
            values |= more_values
        return kinds, values
    if typing.get_origin(hint) is typing.Literal:
        return set(), set(typing.get_args(hint))
    return {JSON_TYPES[typing.get_origin(hint) or hint]}, set()


def test_every_key_is_read_by_a_setting_and_every_setting_is_a_key():
    read = {key for cls in SETTINGS for key in _keys(cls)}
    assert sorted(set(LEAVES) - read) == [], "keys of the schema no rule's settings read"
    assert sorted(read - set(LEAVES)) == [], "settings fields that are not keys of the schema"


@pytest.mark.parametrize("cls", SETTINGS, ids=lambda cls: cls.__name__)
def test_settings_types_are_the_schemas(cls):
    for key, hint in _keys(cls).items():
        kinds, values = _schema_types(LEAVES[key])
        hint_kinds, hint_values = _hint_types(hint)
        assert hint_values == values, f"{cls.__name__}: {key}'s choices are {hint_values}, the schema's {values}"
        assert hint_kinds == kinds, f"{cls.__name__}: {key} is {hint_kinds}, the schema's {kinds}"


def test_every_key_but_the_paths_has_a_default_and_a_description():
    required = {"data_root", "sequences", "markers", "truth_root", "demo.enabled"}
    for key, field in LEAVES.items():
        assert field.get("description"), f"{key} has no description"
        assert ("default" in field) != (key in required), f"{key}: default {field.get('default')!r}"


def test_config_yaml_sets_only_the_keys_without_a_default():
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    assert config == {
        "data_root": "data",
        "sequences": "data/sequences.tsv",
        "markers": "data/markers.tsv",
        "truth_root": "groundtruth",
        "demo": {"enabled": True},
    }
    check_config(config)
    assert config["register"]["samples"] == LEAVES["register.samples"]["default"]  # filled in from the schema


def test_settings_round_trip_through_a_rules_params():
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    check_config(config)
    for cls in SETTINGS:
        built = S.from_config(cls, config)
        assert S.from_params(cls, S.as_params(built)) == built


def test_no_rule_or_script_names_a_config_key():
    """Rules get their settings from ``settings(S.<Class>)`` and the workflow's own keys through
    ``capture4d.settings.Workflow``: no rule file, Snakefile or script indexes the configuration,
    which would be a second place that names a key."""
    for path in [ROOT / "Snakefile", *sorted((ROOT / "rules").glob("*.smk")), *sorted((ROOT / "scripts").glob("*.py"))]:
        for number, line in enumerate(path.read_text().splitlines(), 1):
            assert not re.search(r"\bconfig\[|\bconfig\.get\(|snakemake\.config", line), f"{path.name}:{number}: {line}"
