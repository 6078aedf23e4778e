"""mkdocs hook: the configuration reference and the rules page, written at build time.

Both pages are made from the files they describe, so that they cannot drift and nothing generated
is committed:

- ``config.md`` from ``schemas/config.schema.yaml``: every key as its dotted path, its type,
  choices or range, its default and its ``description``;
- ``rules.md`` from ``Snakefile`` and ``rules/*.smk``: every ``rule NAME:`` and
  ``checkpoint NAME:`` with the docstring that follows it and its ``output:`` entries as written,
  grouped by file.

Both are parsed generically: no key, rule or rule file is named here.
"""

from __future__ import annotations

import ast
import json
import re
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml
from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = ROOT / "schemas" / "config.schema.yaml"
RULE_FILES = ("Snakefile", "rules/*.smk")
RULE = re.compile(r"^(?P<indent>[ \t]*)(?P<kind>rule|checkpoint)\s+(?P<name>\w+)\s*:\s*(#.*)?$")
INCLUDE = re.compile(r"^\s*include:\s*[\"']([^\"']+)[\"']", re.M)
DIRECTIVE = re.compile(r"^(?P<indent>[ \t]*)(?P<name>\w+)\s*:(?!:)")

# ---------------------------------------------------------------------------------------------
# The configuration reference


def _pointer(root: dict, ref: str) -> dict:
    if not ref.startswith("#/"):
        raise ValueError(f"{SCHEMA}: only references inside the schema are supported, got {ref!r}")
    node: Any = root
    for part in ref[2:].split("/"):
        node = node[part.replace("~1", "/").replace("~0", "~")]
    return node


def resolve(node: dict, root: dict) -> dict:
    """The node with its ``$ref`` merged in (the node's own keys win), followed until none is left."""
    while "$ref" in node:
        target = _pointer(root, node["$ref"])
        node = {**target, **{key: value for key, value in node.items() if key != "$ref"}}
    return node


def literal(value: Any) -> str:
    """A value as a user writes it in YAML, for a code span."""
    if isinstance(value, str):
        return value if value else '""'
    return json.dumps(value, ensure_ascii=False)


def _bounds(node: dict) -> str:
    low = ""
    if "exclusiveMinimum" in node:
        low = f"{node['exclusiveMinimum']} <"
    elif "minimum" in node:
        low = f"{node['minimum']} ≤"
    high = ""
    if "exclusiveMaximum" in node:
        high = f"< {node['exclusiveMaximum']}"
    elif "maximum" in node:
        high = f"≤ {node['maximum']}"
    if low and high:
        return f"{low} value {high}"
    if low:
        return (">" if low.endswith("<") else "≥") + " " + low.split()[0]
    return high


def _count(node: dict, what: str, unit: str) -> str:
    low, high = node.get(f"min{what}"), node.get(f"max{what}")
    if low is not None and low == high:
        return f"exactly {low} {unit}"
    if low is not None and high is not None:
        return f"{low} to {high} {unit}"
    if low is not None:
        return "not empty" if low == 1 and what == "Length" else f"at least {low} {unit}"
    if high is not None:
        return f"at most {high} {unit}"
    return ""


def kind(node: dict, root: dict) -> str:
    """What a value may be: its type, choices, range, length or pattern, in a few words."""
    node = resolve(node, root)
    if "const" in node:
        return f"`{literal(node['const'])}`"
    if "enum" in node:
        return "one of " + ", ".join(f"`{literal(value)}`" for value in node["enum"])
    for key in ("oneOf", "anyOf"):
        if key in node:
            return " or ".join(kind(alternative, root) for alternative in node[key])
    types = node.get("type", "any value")
    names = [types] if isinstance(types, str) else list(types)
    text = " or ".join("`null`" if name == "null" else name for name in names)
    details = []
    if "array" in names:
        if "items" in node:
            item = kind(node["items"], root)
            text = text.replace("array", f"list of ({item})" if "," in item else f"list of {item}")
        else:
            text = text.replace("array", "list")
        details.append(_count(node, "Items", "items"))
    if "string" in names:
        details.append(_count(node, "Length", "characters"))
        if "pattern" in node:
            details.append(f"matching `{node['pattern']}`")
    details.append(_bounds(node))
    details = [detail for detail in details if detail]
    return ", ".join([text, *details])


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def _default(name: str, node: dict, parent: dict) -> str:
    if "default" in node:
        return f"`{literal(node['default'])}`"
    if name in parent.get("required", ()):
        return "none: set in `config.yaml`"
    return "none"


def _is_section(node: dict) -> bool:
    return "properties" in node


def _anchor(path: str) -> str:
    return "key-" + path.replace(".", "-").replace("_", "-")


def leaves(schema: dict) -> Iterator[tuple[str, dict, dict]]:
    """(dotted path, resolved node, parent) of every key that is not itself a section, in schema order."""

    def walk(node: dict, prefix: str) -> Iterator[tuple[str, dict, dict]]:
        for name, child in node.get("properties", {}).items():
            child = resolve(child, schema)
            path = f"{prefix}{name}"
            if _is_section(child):
                yield from walk(child, path + ".")
            else:
                yield path, child, node

    yield from walk(resolve(schema, schema), "")


def _section(path: str, node: dict, schema: dict, depth: int) -> list[str]:
    lines = []
    if path:
        lines += [f"{'#' * min(depth + 1, 6)} `{path}` {{#{_anchor(path)}}}", ""]
        if node.get("description"):
            lines += [_cell(node["description"]), ""]
    rows, sections = [], []
    for name, child in node.get("properties", {}).items():
        child = resolve(child, schema)
        child_path = f"{path}.{name}" if path else name
        if _is_section(child):
            sections.append((child_path, child))
        else:
            description = _cell(child.get("description", ""))
            rows.append(
                f"| `{child_path}` | {_cell(kind(child, schema))} | {_default(name, child, node)} | {description} |"
            )
    if rows:
        if not path:
            lines += ["## Top-level keys {#key-top-level}", ""]
        lines += ["| key | value | default | what it does |", "|---|---|---|---|", *rows, ""]
    for child_path, child in sections:
        lines += _section(child_path, child, schema, depth + 1)
    return lines


def config_reference(path: Path = SCHEMA) -> str:
    """The configuration reference page (Markdown) from the schema at ``path``."""
    schema = yaml.safe_load(path.read_text())
    root = resolve(schema, schema)
    lines = [
        "# Configuration reference",
        "",
        "<!-- Generated at build time from schemas/config.schema.yaml (docs/hooks/reference.py). -->",
        "",
        _cell(root.get("description", "")),
        "",
        "Set a key in your own file (`snakemake --configfile my.yaml`, merged over `config.yaml`) or on the "
        "command line, a nested key as YAML under its top-level key: "
        "`snakemake --config 'scene={tsdf: {voxel_m: 0.02}}'`. Every value is checked against the schema "
        "before anything runs"
        + (", and a key that is not listed here is an error." if root.get("additionalProperties") is False else "."),
        "",
        "*value* is the type and the allowed values (a range, a set of choices); *default* is what the key "
        "takes when no file sets it.",
        "",
    ]
    lines += _section("", root, schema, 0)
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# The rules page


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _docstring(body: list[str]) -> tuple[str, int]:
    """The docstring at the start of a rule's body and how many lines it takes ("" and 0 if none)."""
    first = next((i for i, line in enumerate(body) if line.strip()), None)
    if first is None or not body[first].lstrip().startswith(('"', "'")):
        return "", 0
    for end in range(first, len(body)):
        text = "\n".join(line.strip() for line in body[first : end + 1])
        try:
            value = ast.literal_eval(text)
        except (SyntaxError, ValueError):
            continue
        if isinstance(value, str):
            return re.sub(r"``([^`]+)``", r"`\1`", " ".join(value.split())), end + 1
    return "", 0


def _directive(body: list[str], name: str) -> str | None:
    """A directive's entries as written (dedented), from a rule's body; None when it has none."""
    level = min((_indent(line) for line in body if line.strip()), default=0)
    for i, line in enumerate(body):
        match = DIRECTIVE.match(line)
        if not match or _indent(line) != level or match["name"] != name:
            continue
        rest = line[match.end() :].strip()
        block = [rest] if rest and not rest.startswith("#") else []
        for following in body[i + 1 :]:
            if following.strip() and _indent(following) <= level:
                break
            block.append(following)
        return textwrap.dedent("\n".join(block)).strip("\n")
    return None


def parse_rules(text: str) -> list[dict[str, str | None]]:
    """Every rule and checkpoint of a Snakemake file: kind, name, docstring, output as written."""
    lines = text.splitlines()
    rules = []
    for i, line in enumerate(lines):
        match = RULE.match(line)
        if not match:
            continue
        level = _indent(line)
        body = []
        for following in lines[i + 1 :]:
            if following.strip() and _indent(following) <= level:
                break
            body.append(following)
        docstring, skip = _docstring(body)
        rules.append(
            {
                "kind": match["kind"],
                "name": match["name"],
                "doc": docstring,
                "output": _directive(body[skip:], "output"),
            }
        )
    return rules


def _leading_comment(text: str) -> str:
    comment = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        comment.append(line.lstrip("#").strip())
    return " ".join(comment)


def rule_files(root: Path = ROOT) -> list[Path]:
    """The Snakefile and the rule files, in the Snakefile's ``include:`` order (the rest after it, by name)."""
    found: list[Path] = []
    for pattern in RULE_FILES:
        found += sorted(path for path in root.glob(pattern) if path.is_file())
    snakefile = root / RULE_FILES[0]
    text = snakefile.read_text() if snakefile.is_file() else ""
    included = [(root / name).resolve() for name in INCLUDE.findall(text)]
    order = {path: i for i, path in enumerate(included)}
    return sorted(found, key=lambda path: (path != snakefile, order.get(path.resolve(), len(order))))


def rules_page(root: Path = ROOT) -> str:
    """The rules page (Markdown): every rule of ``Snakefile`` and ``rules/*.smk``, grouped by file."""
    lines = [
        "# Rules",
        "",
        "<!-- Generated at build time from the rules' docstrings (docs/hooks/reference.py). -->",
        "",
        "Every rule of the workflow, by the file that holds it, with its docstring and its `output:` as "
        "written in the rule (`{scene}`, `{sequence}` and `{view}` are wildcards; `view` is `v1` or `v2`). "
        "Run one with `snakemake --cores 2 --forcerun RULE` or stop after it with `--until RULE` "
        "(see [Re-runs](reruns.md)); a rule's settings are the configuration keys of its section in the "
        "[configuration reference](config.md).",
        "",
    ]
    for path in rule_files(root):
        text = path.read_text()
        rules = parse_rules(text)
        if not rules:
            continue
        name = path.relative_to(root).as_posix()
        lines += [f"## `{name}` {{#file-{re.sub(r'[^A-Za-z0-9]+', '-', name).strip('-')}}}", ""]
        if _leading_comment(text):
            lines += [_leading_comment(text), ""]
        for rule in rules:
            lines += [f"### `{rule['name']}` {{#{rule['name']}}}", ""]
            if rule["kind"] != "rule":
                lines += [f"*{rule['kind']}*", ""]
            lines += [rule["doc"] or "(no docstring)", ""]
            if rule["output"] is None:
                lines += ["No `output:`: a target, which builds its inputs.", ""]
            else:
                lines += ['```python title="output:"', rule["output"], "```", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# mkdocs events

PAGES = {"config.md": config_reference, "rules.md": rules_page}


def on_files(files: Files, config: Any) -> Files:
    for name, make in PAGES.items():
        files.append(File.generated(config, name, content=make()))
    return files


def on_serve(server: Any, config: Any, builder: Any) -> Any:
    for path in [SCHEMA, *rule_files()]:
        server.watch(str(path))
    return server
