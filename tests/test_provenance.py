"""capture4d.provenance: a script's import closure and the fingerprint of its package code."""

import shutil
from pathlib import Path

from capture4d.provenance import fingerprint, import_closure

ROOT = Path(__file__).resolve().parents[1]


def test_closure_follows_the_package_imports_of_a_script():
    closure = import_closure(ROOT / "scripts/fit_body.py")
    names = {str(p.relative_to(ROOT)) for p in closure.modules}
    assert {
        "scripts/fit_body.py",
        "scripts/_checkout.py",
        "capture4d/__init__.py",
        "capture4d/human/__init__.py",
        "capture4d/human/fit.py",
        "capture4d/logs.py",
    } <= names
    assert not any(name.startswith("capture4d/scene/") for name in names)
    assert {"numpy", "torch"} <= closure.third_party and "capture4d" not in closure.third_party
    assert not closure.third_party & {"os", "json", "__future__"}  # the standard library is not third-party


def test_fingerprint_changes_with_code_not_with_comments(tmp_path):
    for name in ("scripts", "capture4d"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    script, fit = tmp_path / "scripts/fit_body.py", tmp_path / "capture4d/human/fit.py"
    before = fingerprint(script)
    assert before == fingerprint(ROOT / "scripts/fit_body.py")  # the same code in another checkout
    fit.write_text(fit.read_text() + "\n# a comment\n")
    assert fingerprint(script) == before
    fit.write_text(fit.read_text() + "\nCHANGED = 1\n")
    assert fingerprint(script) != before
    assert fingerprint(tmp_path / "scripts/scene_tsdf.py") == fingerprint(ROOT / "scripts/scene_tsdf.py")
