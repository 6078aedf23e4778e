"""Write each rule family's software environment from uv.lock: envs/<family>.yaml (for
`snakemake --sdm conda`) and containers/<family>.Dockerfile (for `snakemake --sdm apptainer`).

    ./run python envs/generate.py            # rewrite the files in this checkout
    ./run python envs/generate.py --out DIR  # write DIR/envs/..., DIR/containers/... instead

A family is the name in a rule's `conda: "../envs/<family>.yaml"` (its `container:` names the
same one). Its packages are the distributions that its rules' scripts import, directly or
through the package (capture4d.provenance.import_closure), and every package they depend on in
uv.lock, with the lock's markers evaluated for Linux x86_64, CPython 3.11; each is pinned to its
locked version, so nothing floats.

Some packages must go in without their dependencies, since pip would otherwise refuse the lock
or add packages it does not have: those whose requirements the lock overrides (pyproject.toml's
[tool.uv] override-dependencies: mediapipe, whose metadata pins numpy<2 and asks for jax; uv.lock
lists the dropped ones under a marker that is never true), and those in METADATA_GAPS. The conda
environment gets them from a post-deploy script beside it (`pip install --no-deps`; Snakemake
runs it once the environment is created); the image installs its whole closure with --no-deps,
since it is complete.

tests/test_environments.py checks that the files in the checkout are the ones this writes, and
that every requirement of every pinned package (the installed metadata) is pinned beside it.
"""

from __future__ import annotations

import argparse
import re
import sys
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from packaging.markers import Marker

ROOT = Path(__file__).resolve().parents[1]
COMMAND = "./run python envs/generate.py"

# The platform the environments are for: a compute node, Linux x86_64 with CPython 3.11
# (Debian 12's Python in the containers; conda-forge's python=3.11).
PLATFORM = {
    "implementation_name": "cpython",
    "implementation_version": "3.11.2",
    "os_name": "posix",
    "platform_machine": "x86_64",
    "platform_python_implementation": "CPython",
    "platform_release": "",
    "platform_system": "Linux",
    "platform_version": "",
    "python_full_version": "3.11.2",
    "python_version": "3.11",
    "sys_platform": "linux",
}

# Import names whose distribution is named otherwise (any other import name is its distribution's
# name; one that is not in uv.lock stops the generator with the way to add it here).
DISTRIBUTIONS = {
    "PIL": "pillow",
    "cv2": "opencv-python-headless",
    "imageio_ffmpeg": "imageio-ffmpeg",
    "sklearn": "scikit-learn",
    "skimage": "scikit-image",
    "spectacularAI": "spectacularai",
    "yaml": "pyyaml",
}

# Packages whose installed metadata asks for a package that uv.lock does not have, with the reason.
METADATA_GAPS = {
    "open3d": "its Linux wheel asks for ipywidgets, Jupyter widgets that no rule imports and uv.lock does "
    "not have; pip would add the newest",
}

# What a family needs besides Python packages: Debian packages in its image (the libraries its
# wheels load and do not carry: Open3D's libGL, libEGL and OpenMP, librealsense's libusb,
# pymeshlab's libOpenGL, without which its filter plugins, the meshing one included, do not
# load; ./run checks the same libraries on a host), and conda-forge packages beside python in its
# conda environment (the SpectacularAI SDK runs ffmpeg and ffprobe).
DEBIAN = {"spectacularai": ["ffmpeg"]}
DEBIAN_DEFAULT = ["libgl1", "libegl1", "libopengl0", "libgomp1", "libusb-1.0-0"]
CONDA = {"spectacularai": ["ffmpeg"]}
# Environment variables of an image (MuJoCo renders headless through EGL).
IMAGE_ENV = {"sim": {"MUJOCO_GL": "egl"}}
# One line on each family, for the files' headers.
PURPOSE = {
    "demo": "the demo capture's generation: Open3D ray casting, the body model in PyTorch",
    "scene": "the scene branch and the views: COLMAP (pycolmap), TSDF fusion (Open3D), meshing (pymeshlab)",
    "human": "keypoints (MediaPipe), triangulation, the SMPL fit (PyTorch), evaluation, QC and the overlay video",
    "sim": "the simulator export: humanoid MJCF, scene colliders (CoACD), the MuJoCo replay",
    "spectacularai": "SpectacularAI recordings: the SDK's VIO (free for non-commercial use only), with ffmpeg",
}


def normalize(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def rule_families(root: Path = ROOT) -> dict[str, tuple[str, str]]:
    """rule -> (its script's file name, its family), for every rule with a script in rules/*.smk."""
    rules = {}
    for smk in sorted((root / "rules").glob("*.smk")):
        for block in re.split(r"^\s*(?=(?:rule|checkpoint) \w+:)", smk.read_text(), flags=re.M):
            name = re.match(r"(?:rule|checkpoint) (\w+):", block)
            script = re.search(r'script:\s*"\.\./scripts/(\w+\.py)"', block)
            if not (name and script):
                continue
            conda = re.search(r'conda:\s*"\.\./envs/([a-z]+)\.yaml"', block)
            container = re.search(r'container:\s*CONTAINER\.format\("([a-z]+)"\)', block)
            if not conda or not container or conda.group(1) != container.group(1):
                raise SystemExit(
                    f'{smk}: rule {name.group(1)} needs conda: "../envs/<family>.yaml" and '
                    f'container: CONTAINER.format("<family>") naming the same family'
                )
            rules[name.group(1)] = (script.group(1), conda.group(1))
    return rules


def family_imports(root: Path = ROOT) -> dict[str, dict[str, set[str]]]:
    """family -> {rule: the third-party top-level names its script imports}."""
    sys.path.insert(0, str(root))
    from capture4d.provenance import import_closure

    families: dict[str, dict[str, set[str]]] = {}
    for rule, (script, family) in sorted(rule_families(root).items()):
        families.setdefault(family, {})[rule] = import_closure(root / "scripts" / script).third_party
    return families


@dataclass
class Lock:
    packages: dict[str, dict]
    overrides: list[dict]  # [manifest] overrides: pyproject.toml's override-dependencies

    @classmethod
    def read(cls, path: Path) -> Lock:
        lock = tomllib.loads(path.read_text())
        return cls({normalize(p["name"]): p for p in lock["package"]}, lock.get("manifest", {}).get("overrides", []))

    def version(self, name: str) -> str:
        return self.packages[name]["version"]

    def dependencies(self, name: str, extras: Iterable[str] = ()) -> list[tuple[str, tuple[str, ...]]]:
        """The package's (and its ``extras``') dependencies on this platform: (name, their extras)."""
        package = self.packages[name]
        entries = list(package.get("dependencies", []))
        for extra in extras:
            entries += package.get("optional-dependencies", {}).get(extra, [])
        return [
            (normalize(entry["name"]), tuple(entry.get("extra", ())))
            for entry in entries
            if "marker" not in entry or Marker(entry["marker"]).evaluate(PLATFORM)
        ]

    def overridden(self) -> set[str]:
        """Packages some of whose requirements the lock drops (an override's marker that is never
        true): pip would install those, or refuse the lock's versions."""
        dropped = {normalize(o["name"]) for o in self.overrides if "marker" in o}
        return {
            name
            for name, package in self.packages.items()
            if any(normalize(d["name"]) in dropped and "marker" in d for d in package.get("dependencies", []))
        }

    def closure(self, roots: Iterable[str]) -> set[str]:
        """``roots`` and everything they depend on, on this platform."""
        seen: dict[str, set[str]] = {}
        queue = [(normalize(root), ()) for root in roots]
        while queue:
            name, extras = queue.pop()
            if name not in self.packages:
                raise SystemExit(f"uv.lock has no package {name!r}")
            if name in seen and seen[name].issuperset(extras):
                continue
            seen.setdefault(name, set()).update(extras)
            queue += self.dependencies(name, extras)
        return set(seen)


def distribution(import_name: str, lock: Lock) -> str:
    name = DISTRIBUTIONS.get(import_name, normalize(import_name))
    if name not in lock.packages:
        raise SystemExit(
            f"import {import_name!r}: uv.lock has no distribution {name!r}; add the distribution "
            f"that provides it to DISTRIBUTIONS in {Path(__file__).relative_to(ROOT)}"
        )
    return name


@dataclass
class Family:
    name: str
    rules: dict[str, set[str]]  # rule -> its third-party imports
    imports: dict[str, str]  # import name -> distribution
    pins: list[tuple[str, str]]  # (distribution, version), installed with their dependencies pinned
    no_deps: list[tuple[str, str]]  # installed without their dependencies (conda: after the others)


def families(root: Path = ROOT) -> list[Family]:
    lock = Lock.read(root / "uv.lock")
    overridden = lock.overridden() | set(METADATA_GAPS)
    result = []
    for name, rules in sorted(family_imports(root).items()):
        imports = {module: distribution(module, lock) for module in sorted(set().union(*rules.values()))}
        closure = lock.closure(imports.values())
        pins = sorted((dist, lock.version(dist)) for dist in closure)
        result.append(
            Family(
                name,
                rules,
                imports,
                [pin for pin in pins if pin[0] not in overridden],
                [pin for pin in pins if pin[0] in overridden],
            )
        )
    return result


def _comment(text: str, width: int = 100) -> list[str]:
    lines, line = [], "#"
    for word in text.split():
        if len(line) + 1 + len(word) > width and line != "#":
            lines.append(line)
            line = "#"
        line += " " + word
    return [*lines, line]


def _header(family: Family, what: str) -> list[str]:
    imports = ", ".join(m if m == d else f"{m} ({d})" for m, d in family.imports.items())
    return [
        f"# GENERATED by `{COMMAND}` from uv.lock: do not edit; run it again after a change to",
        "# uv.lock or to what the rules import (tests/test_environments.py checks that this file is current).",
        *_comment(
            f"{what} of the rule family {family.name!r}: {PURPOSE.get(family.name, family.name)}. "
            f"Rules: {', '.join(sorted(family.rules))}. They import {imports}. "
            f"Its {len(family.pins) + len(family.no_deps)} packages are those and everything they depend on in "
            "uv.lock (Linux x86_64, CPython 3.11), each at its locked version."
        ),
    ]


def _why_no_deps(family: Family) -> str:
    reasons = [
        f"{name}: {METADATA_GAPS[name]}" if name in METADATA_GAPS else f"{name}: uv.lock overrides its requirements"
        for name, _ in family.no_deps
    ]
    return "; ".join(reasons)


def conda_environment(family: Family) -> dict[str, str]:
    """envs/<family>.yaml, and the post-deploy script of the packages that go in without their dependencies."""
    names = ", ".join(n for n, _ in family.no_deps)
    lines = [
        *_header(family, "The conda environment (snakemake --sdm conda)"),
        *(
            _comment(
                f"Not listed here: {names}, which {family.name}.post-deploy.sh installs without dependencies "
                "once the environment is created (Snakemake runs it)."
            )
            if family.no_deps
            else []
        ),
        f"name: capture4d-{family.name}",
        "channels: [conda-forge]",
        "dependencies:",
        "  - python=3.11",
        *(f"  - {package}" for package in CONDA.get(family.name, [])),
        "  - pip",
        "  - pip:",
        *(f"      - {n}=={v}" for n, v in family.pins),
    ]
    files = {f"envs/{family.name}.yaml": "\n".join(lines) + "\n"}
    if family.no_deps:
        files[f"envs/{family.name}.post-deploy.sh"] = "\n".join(
            [
                "#!/usr/bin/env bash",
                *_header(family, f"The post-deploy script of envs/{family.name}.yaml"),
                *_comment(
                    "Run by snakemake --sdm conda once the environment is created. Without their "
                    f"dependencies (those they need are in the environment already): {_why_no_deps(family)}."
                ),
                "set -euo pipefail",
                "pip install --no-deps " + " ".join(f"{n}=={v}" for n, v in family.no_deps),
                "",
            ]
        )
    return files


def dockerfile(family: Family) -> str:
    debian = " ".join(DEBIAN.get(family.name, DEBIAN_DEFAULT))
    pins = sorted(family.pins + family.no_deps)
    lines = [
        *_header(family, "The container image (snakemake --sdm apptainer)"),
        f"# Build: containers/build.sh {family.name} (on a local Debian 12 base; no registry needed).",
        "# PIP_CERT, PIP_FIND_LINKS and PIP_NO_INDEX go to pip when given (containers/build.sh --cache).",
        "ARG BASE=localhost/capture4d/base:bookworm",
        "FROM ${BASE}",
        "ARG PIP_CERT",
        "ARG PIP_FIND_LINKS",
        "ARG PIP_NO_INDEX",
        "RUN apt-get update \\",
        f" && apt-get install -y --no-install-recommends {debian} \\",
        " && rm -rf /var/lib/apt/lists/*",
        *_comment(
            "--no-deps: the closure is complete and pinned, so pip has nothing to resolve"
            + (
                f"; and it would not install {', '.join(n for n, _ in family.no_deps)} as locked otherwise: "
                f"{_why_no_deps(family)}"
                if family.no_deps
                else ""
            )
            + "."
        ),
        "RUN python3.11 -m venv /opt/capture4d \\",
        " && /opt/capture4d/bin/pip install --no-cache-dir --no-deps \\",
        " \\\n".join(f"      {n}=={v}" for n, v in pins),
        "ENV PATH=/opt/capture4d/bin:$PATH",
        *(f"ENV {key}={value}" for key, value in IMAGE_ENV.get(family.name, {}).items()),
    ]
    return "\n".join(lines) + "\n"


def generate(found: list[Family]) -> dict[str, str]:
    """Relative path -> content of every generated file."""
    files = {}
    for family in found:
        files.update(conda_environment(family))
        files[f"containers/{family.name}.Dockerfile"] = dockerfile(family)
    return files


def stale(root: Path, files: dict[str, str]) -> list[Path]:
    """Generated files of families that no longer exist."""
    present = [*root.glob("envs/*.yaml"), *root.glob("envs/*.post-deploy.sh"), *root.glob("containers/*.Dockerfile")]
    return sorted(path for path in present if str(path.relative_to(root)) not in files)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT, help="where to write envs/ and containers/ (default: here)")
    args = parser.parse_args()
    found = families(ROOT)
    files = generate(found)
    for relative, text in files.items():
        path = args.out / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        if relative.endswith(".sh"):
            path.chmod(0o755)
    if args.out.resolve() == ROOT:
        for path in stale(ROOT, files):
            path.unlink()
            print(f"removed {path.relative_to(ROOT)} (no rule uses its family)")
    for family in found:
        print(
            f"{family.name}: {len(family.pins) + len(family.no_deps)} packages "
            f"({len(family.imports)} imported; without dependencies: {[n for n, _ in family.no_deps] or 'none'})"
        )


if __name__ == "__main__":
    main()
