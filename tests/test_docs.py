"""The documentation: `mkdocs build --strict` succeeds (no broken link or anchor, no warning), the README
stays short, and the generated pages name every configuration key of the schema and every rule."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
MAX_README_LINES = 150
RULE = re.compile(r"^\s*(?:rule|checkpoint)\s+(\w+)\s*:", re.M)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(ROOT / "mkdocs.yml")]
        + ["--site-dir", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    log = result.stdout + result.stderr
    assert result.returncode == 0, log
    assert "WARNING" not in log, log
    return out


def _resolve(node: dict, schema: dict) -> dict:
    while "$ref" in node:
        target = schema
        for part in node["$ref"].removeprefix("#/").split("/"):
            target = target[part]
        node = {**target, **{key: value for key, value in node.items() if key != "$ref"}}
    return node


def schema_leaves(node: dict, schema: dict, prefix: str = "") -> list[str]:
    """Every key of the schema that is not itself a section, as its dotted path."""
    paths = []
    for name, child in _resolve(node, schema).get("properties", {}).items():
        child = _resolve(child, schema)
        if "properties" in child:
            paths += schema_leaves(child, schema, f"{prefix}{name}.")
        else:
            paths.append(prefix + name)
    return paths


def test_mkdocs_build_is_strict_clean(site):
    assert (site / "index.html").is_file()


def test_readme_is_short():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= MAX_README_LINES, f"README.md has {len(lines)} lines (at most {MAX_README_LINES})"


def test_config_reference_names_every_key(site):
    schema = yaml.safe_load((ROOT / "schemas" / "config.schema.yaml").read_text())
    leaves = schema_leaves(schema, schema)
    assert len(leaves) > 10
    page = (site / "config" / "index.html").read_text()
    missing = [path for path in leaves if f"<code>{path}</code>" not in page]
    assert not missing, missing


def test_rules_page_names_every_rule(site):
    rules = [name for path in sorted((ROOT / "rules").glob("*.smk")) for name in RULE.findall(path.read_text())]
    assert rules
    page = (site / "rules" / "index.html").read_text()
    missing = [name for name in rules if f'id="{name}"' not in page]
    assert not missing, missing
