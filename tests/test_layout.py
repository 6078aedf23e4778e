"""The layout a newcomer relies on: rule R of rules/B.smk runs scripts/R.py, which calls the function
R of capture4d/B/stages/R.py; the package's modules import only from their own layer or below; and
nothing outside the optional monocular branch imports it."""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "capture4d"
# Lowest first. A module may import from its own package, its layer's and the layers below; the
# monocular baseline (mono) is on top, and only itself imports it.
LAYERS = (
    {"io", "geometry", "logs", "schema", "provenance"},
    {"config", "sheet", "body"},
    {"settings", "contracts"},
    {"scene"},
    {"views"},
    {"keypoints"},
    {"human"},
    {"sim", "qc", "demo", "viewer"},
    {"mono"},
)
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}
RULE = re.compile(r"^\s*(?:rule|checkpoint) (\w+):", re.M)


def _rules() -> list[tuple[str, str]]:
    """(branch, rule) of every rule that runs a script; targets (rules without one) are left out."""
    found = []
    for path in sorted((ROOT / "rules").glob("*.smk")):
        text = path.read_text()
        starts = [m for m in RULE.finditer(text)]
        for m, nxt in zip(starts, [*starts[1:], None]):
            body = text[m.end() : nxt.start() if nxt else len(text)]
            if "script:" in body:
                found.append((path.stem, m.group(1)))
    return found


def _top_package(path: Path) -> str:
    return path.relative_to(PACKAGE).parts[0].removesuffix(".py")


def _imported_packages(path: Path) -> set[str]:
    """The top-level modules of capture4d that ``path`` imports (relative or absolute)."""
    package = path.relative_to(ROOT).parent.parts  # a relative import's first dot: the module's folder
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(package[: len(package) - node.level + 1])
                names = [*base, *(node.module.split(".") if node.module else [])]
            else:
                names = (node.module or "").split(".")
            if names[0] == "capture4d":
                found |= {names[1]} if len(names) > 1 else {alias.name for alias in node.names}
        elif isinstance(node, ast.Import):
            found |= {a.name.split(".")[1] for a in node.names if a.name.startswith("capture4d.")}
    return found


@pytest.mark.parametrize("branch, rule", _rules(), ids=lambda value: value)
def test_rule_script_and_stage_function_share_the_rules_name(branch, rule):
    script = ROOT / "scripts" / f"{rule}.py"
    stage = PACKAGE / branch / "stages" / f"{rule}.py"
    assert script.is_file() and stage.is_file(), (script, stage)
    assert f'"../scripts/{rule}.py"' in (ROOT / "rules" / f"{branch}.smk").read_text()
    functions = {node.name for node in ast.parse(stage.read_text()).body if isinstance(node, ast.FunctionDef)}
    assert rule in functions, f"{stage} has no function {rule}"
    assert re.search(rf"^from capture4d\.{branch}\.stages\.{rule} import .*\b{rule}\b", script.read_text(), re.M)


def test_every_package_module_is_in_a_layer():
    tops = {_top_package(path) for path in PACKAGE.rglob("*.py")} - {"__init__"}
    assert tops == set(LAYER), f"modules outside LAYERS: {tops - set(LAYER)}, gone: {set(LAYER) - tops}"


def test_no_module_imports_a_higher_layer():
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.parent == PACKAGE and path.name == "__init__.py":
            continue
        own = _top_package(path)
        for imported in _imported_packages(path) - {own}:
            if LAYER[imported] > LAYER[own]:
                upward.append(f"{path.relative_to(ROOT)} ({own}) imports {imported}")
    assert not upward, upward


def test_only_the_monocular_branch_imports_it():
    for path in sorted(PACKAGE.rglob("*.py")):
        if _top_package(path) != "mono":
            assert "mono" not in _imported_packages(path), path.relative_to(ROOT)


def test_every_package_import_resolves_to_a_module():
    """Imports inside functions too (mypy is told to skip what it cannot find): each names a module
    or a package of this checkout."""
    unresolved = []
    for path in sorted(PACKAGE.rglob("*.py")):
        package = path.relative_to(ROOT).parent.parts
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("capture4d")):
                base = list(package[: len(package) - node.level + 1]) if node.level else []
                module = [*base, *(node.module.split(".") if node.module else [])]
                target = ROOT.joinpath(*module)
                if not (target.with_suffix(".py").is_file() or (target / "__init__.py").is_file()):
                    unresolved.append(
                        f"{path.relative_to(ROOT)}:{node.lineno}: from {'.' * node.level}{node.module or ''}"
                    )
    assert not unresolved, unresolved
