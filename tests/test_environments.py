"""envs/*.yaml and containers/*.Dockerfile pin exactly the versions of uv.lock."""
import re
import tomllib
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PIN = re.compile(r"([A-Za-z0-9_.-]+)==([A-Za-z0-9_.+-]+)")


def _locked() -> dict[str, str]:
    lock = tomllib.loads((ROOT / "uv.lock").read_text())
    return {p["name"].lower().replace("_", "-"): p["version"] for p in lock["package"]}


def _env_pins(path: Path) -> dict[str, str]:
    env = yaml.safe_load(path.read_text())
    pip = next(d["pip"] for d in env["dependencies"] if isinstance(d, dict) and "pip" in d)
    return dict(PIN.fullmatch(line).groups() for line in pip)


ENVS = sorted((ROOT / "envs").glob("*.yaml"))


@pytest.mark.parametrize("env", ENVS, ids=lambda p: p.name)
def test_env_pins_match_lock(env):
    locked = _locked()
    pins = _env_pins(env)
    assert pins, f"{env.name} pins nothing"
    for name, version in pins.items():
        assert locked.get(name.lower()) == version, f"{env.name}: {name}=={version}, uv.lock has {locked.get(name.lower())}"
    python = next(d for d in yaml.safe_load(env.read_text())["dependencies"] if isinstance(d, str) and d.startswith("python"))
    assert python == "python=3.11"


@pytest.mark.parametrize("env", ENVS, ids=lambda p: p.name)
def test_container_installs_the_same_pins(env):
    dockerfile = ROOT / "containers" / f"{env.stem}.Dockerfile"
    assert dockerfile.is_file(), f"no container recipe for {env.name}"
    text = dockerfile.read_text()
    assert "ARG BASE=localhost/capture4d/base:bookworm\nFROM ${BASE}\n" in text  # containers/build.sh's base
    assert dict(PIN.findall(text)) == _env_pins(env)


def test_every_rule_environment_exists():
    rules = "\n".join(p.read_text() for p in (ROOT / "rules").glob("*.smk"))
    used = set(re.findall(r'"\.\./envs/([a-z]+)\.yaml"', rules))
    assert used and used == {p.stem for p in ENVS}
    assert set(re.findall(r'CONTAINER\.format\("([a-z]+)"\)', rules)) == used


def test_container_directives_resolve_to_the_images_build_sh_makes():
    """Each rule's container: URL is an image containers/build.sh builds, and build.sh's .simg
    name for it is where `snakemake --sdm apptainer` looks before it pulls."""
    import subprocess
    from types import SimpleNamespace

    from snakemake.deployment.singularity import Image

    dag = SimpleNamespace(workflow=SimpleNamespace(persistence=SimpleNamespace(container_img_path="/prefix")))

    listed = subprocess.run([str(ROOT / "containers/build.sh"), "--list"], capture_output=True, text=True,
                            check=True).stdout.split("\n")
    images = {line.split()[2]: line.split() for line in listed if line}
    version = re.search(r'^VERSION = "(.+)"$', (ROOT / "rules/common.smk").read_text(), re.M).group(1)
    rules = "\n".join(p.read_text() for p in (ROOT / "rules").glob("*.smk"))
    for family in set(re.findall(r'CONTAINER\.format\("([a-z]+)"\)', rules)):
        url = f"docker://capture4d/{family}:{version}"  # CONTAINER in rules/common.smk
        assert url in images, url
        _, image, _, simg = images[url]
        assert image == f"localhost/capture4d/{family}:{version}"
        assert Path(Image(url, dag, is_containerized=False).path) == Path("/prefix", simg)
    assert re.search(r'^CONTAINER = f"docker://capture4d/\{\{\}\}:\{VERSION\}"', (ROOT / "rules/common.smk").read_text(),
                     re.M)
