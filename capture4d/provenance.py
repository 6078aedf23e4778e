"""What a rule's script runs: the modules of this package it imports (directly or through other
modules, imports inside functions included), the third-party packages they import, and a
fingerprint of that code.

The workflow passes the fingerprint to each rule as a parameter, so that a change to the
package's code re-runs the rules whose scripts import it (Snakemake's own code trigger sees
only the script). The fingerprint hashes each module's syntax tree, so comments and formatting
do not count as a change. ``tests/test_environments.py`` checks each rule's software
environment against the third-party imports.
"""

from __future__ import annotations

import ast
import hashlib
import sys
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.name


@dataclass
class Closure:
    """``modules``: the files of this checkout that run (the script, its helpers, the package's
    modules and their ``__init__.py``); ``third_party``: top-level import names from elsewhere."""

    modules: set[Path] = field(default_factory=set)
    third_party: set[str] = field(default_factory=set)


def _module_file(name: str, roots: tuple[Path, ...]) -> Path | None:
    """The file of a dotted module name under one of ``roots`` (a package's ``__init__.py``)."""
    for root in roots:
        base = root.joinpath(*name.split("."))
        for candidate in (base.with_suffix(".py"), base / "__init__.py"):
            if candidate.is_file():
                return candidate
    return None


# The parsed modules, by path and version (modification time and size): a workflow parses
# the same modules for each of its rules.
def _version(path: Path) -> tuple[int, int]:
    stat = path.stat()
    return stat.st_mtime_ns, stat.st_size


@cache
def _tree(path: Path, version: tuple[int, int]) -> ast.Module:
    return ast.parse(path.read_text(), str(path))


@cache
def _syntax_hash(path: Path, version: tuple[int, int]) -> bytes:
    """The module's syntax, without comments and layout."""
    return hashlib.sha256(ast.dump(_tree(path, version)).encode()).digest()


@cache
def _imported_names(path: Path, version: tuple[int, int], package: str | None) -> tuple[str, ...]:
    """Absolute dotted names that ``path`` imports; ``from a import b`` gives ``a`` and ``a.b``
    (b may be a submodule). ``package`` is the dotted package of ``path``, for relative imports."""
    names = []
    for node in ast.walk(_tree(path, version)):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = (package or "").split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            names.append(base)
            names += [f"{base}.{alias.name}" for alias in node.names]
    return tuple(names)


def _package_of(path: Path, root: Path) -> str | None:
    """The dotted package a file under ``root`` lives in (``capture4d.human`` for capture4d/human/fit.py)."""
    if not path.is_relative_to(root):
        return None
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts if path.name == "__init__.py" else parts[:-1])


def import_closure(script: str | Path) -> Closure:
    """The closure of ``script``'s imports, resolved in its own folder (its helper modules) and the
    checkout it belongs to (``scripts/x.py``'s parent: the package there is the one that runs,
    as ``scripts/_checkout.py`` puts it first on the path)."""
    script = Path(script).resolve()
    roots = (script.parent, script.parents[1])
    closure = Closure()
    queue = [script]
    while queue:
        path = queue.pop()
        if path in closure.modules:
            continue
        closure.modules.add(path)
        for name in _imported_names(path, _version(path), _package_of(path, roots[1])):
            top = name.split(".")[0]
            if top == PACKAGE or _module_file(top, roots[:1]):
                parts = name.split(".")
                for i in range(1, len(parts) + 1):  # a module imports its packages' __init__ first
                    found = _module_file(".".join(parts[:i]), roots)
                    if found and found not in closure.modules:
                        queue.append(found)
            elif top and top not in sys.stdlib_module_names and top != "__main__":
                closure.third_party.add(top)
    return closure


def fingerprint(script: str | Path) -> str:
    """A short hash of the syntax of every module of this package that ``script`` imports."""
    script = Path(script).resolve()
    package = script.parents[1] / PACKAGE
    digest = hashlib.sha256()
    for path in sorted(import_closure(script).modules):
        if path.is_relative_to(package):
            digest.update(str(path.relative_to(package)).encode())
            digest.update(_syntax_hash(path, _version(path)))
    return digest.hexdigest()[:16]
