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
    """The pip pins of an environment file, and of its post-deploy script (packages that go in
    without their dependencies)."""
    env = yaml.safe_load(path.read_text())
    pip = next(d["pip"] for d in env["dependencies"] if isinstance(d, dict) and "pip" in d)
    pins = dict(PIN.fullmatch(line).groups() for line in pip)
    post_deploy = path.with_suffix(".post-deploy.sh")
    if post_deploy.is_file():
        pins.update(PIN.findall(post_deploy.read_text()))
    return pins


ENVS = sorted((ROOT / "envs").glob("*.yaml"))


@pytest.mark.parametrize("env", ENVS, ids=lambda p: p.name)
def test_env_pins_match_lock(env):
    locked = _locked()
    pins = _env_pins(env)
    assert pins, f"{env.name} pins nothing"
    for name, version in pins.items():
        assert locked.get(name.lower()) == version, (
            f"{env.name}: {name}=={version}, uv.lock has {locked.get(name.lower())}"
        )
    python = next(
        d for d in yaml.safe_load(env.read_text())["dependencies"] if isinstance(d, str) and d.startswith("python")
    )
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

    listed = subprocess.run(
        [str(ROOT / "containers/build.sh"), "--list"], capture_output=True, text=True, check=True
    ).stdout.split("\n")
    images = {line.split()[2]: line.split() for line in listed if line}
    version = re.search(r'^VERSION = "(.+)"$', (ROOT / "rules/common.smk").read_text(), re.M).group(1)
    rules = "\n".join(p.read_text() for p in (ROOT / "rules").glob("*.smk"))
    for family in set(re.findall(r'CONTAINER\.format\("([a-z]+)"\)', rules)):
        url = f"docker://capture4d/{family}:{version}"  # CONTAINER in rules/common.smk
        assert url in images, url
        _, image, _, simg = images[url]
        assert image == f"localhost/capture4d/{family}:{version}"
        assert Path(Image(url, dag, is_containerized=False).path) == Path("/prefix", simg)
    assert re.search(
        r'^CONTAINER = f"docker://capture4d/\{\{\}\}:\{VERSION\}"', (ROOT / "rules/common.smk").read_text(), re.M
    )


def _rule_scripts() -> dict[str, tuple[str, str]]:
    """rule -> (script, environment family), read from rules/*.smk."""
    rules = {}
    for smk in sorted((ROOT / "rules").glob("*.smk")):
        for block in re.split(r"^\s*(?=(?:rule|checkpoint) \w+:)", smk.read_text(), flags=re.M):
            name = re.match(r"(?:rule|checkpoint) (\w+):", block)
            script = re.search(r'script:\s*"\.\./scripts/(\w+\.py)"', block)
            if name and script:
                env = re.search(r'conda:\s*"\.\./envs/([a-z]+)\.yaml"', block)
                rules[name.group(1)] = (script.group(1), env.group(1) if env else "")
    return rules


# Import names that are not installed here (the SDK is an optional dependency group).
NOT_INSTALLED = {"spectacularAI": "spectacularai"}


def _distributions(import_name: str) -> set[str]:
    from importlib.metadata import packages_distributions

    names = packages_distributions().get(import_name) or [NOT_INSTALLED[import_name]]
    return {name.lower().replace("_", "-") for name in names}


RULES = _rule_scripts()


@pytest.mark.parametrize("rule", sorted(RULES))
def test_rule_environment_provides_what_its_script_imports(rule):
    """Every third-party package that the rule's script imports, directly or through the package
    (imports inside functions included), is pinned in its envs/ file, so in its container too."""
    from capture4d.provenance import import_closure

    script, family = RULES[rule]
    pins = {name.lower().replace("_", "-") for name in _env_pins(ROOT / "envs" / f"{family}.yaml")}
    closure = import_closure(ROOT / "scripts" / script)
    missing = sorted(name for name in closure.third_party if not _distributions(name) & pins)
    assert not missing, f"rule {rule} (scripts/{script}, envs/{family}.yaml) imports {missing}"


def test_every_rule_with_a_script_is_checked():
    rules = "\n".join(p.read_text() for p in (ROOT / "rules").glob("*.smk"))
    assert len(RULES) == len(re.findall(r"^\s*script:", rules, re.M)) >= 25
