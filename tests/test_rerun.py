"""What a change re-runs: `snakemake -n`'s planned jobs after editing the sheet, the config or the
package, on a copy of the tiny capture's finished run (its .snakemake metadata included)."""

import re
import shutil

import pytest

from conftest import ROOT, snakemake, tiny_config, write_config

pytestmark = pytest.mark.workflow

JOB = re.compile(r"^\s*(?:local)?(?:rule|checkpoint) (\w+):$", re.M)


def _finished_copy(demo_run, workdir):
    shutil.copytree(demo_run, workdir, dirs_exist_ok=True, ignore=shutil.ignore_patterns("locks"))
    return workdir


def planned(workdir, *args, **kwargs) -> dict[tuple[str, str], str]:
    """(rule, wildcards) -> reason, for every job a dry run plans (group members included)."""
    result = snakemake(workdir, "-n", *args, **kwargs)
    assert result.returncode == 0, result.stderr[-3000:]
    text = result.stdout
    starts = [m.start() for m in JOB.finditer(text)] + [len(text)]
    jobs = {}
    for start, end in zip(starts, starts[1:]):
        block = text[start:end]
        wildcards = re.search(r"^\s*wildcards: (.*)$", block, re.M)
        reason = re.search(r"^\s*reason: (.*)$", block, re.M)
        jobs[(JOB.match(block).group(1), wildcards.group(1) if wildcards else "")] = reason.group(1) if reason else ""
    return jobs


def _params_changed(jobs) -> set[str]:
    return {rule for (rule, _), reason in jobs.items() if reason.startswith("Params have changed")}


def _set_cell(sheet, scene, sequence, field, change):
    lines = sheet.read_text().splitlines()
    header = lines[0].split("\t")
    for i, line in enumerate(lines[1:], start=1):
        cells = line.split("\t")
        if cells[:2] == [scene, sequence]:
            cells[header.index(field)] = change(cells[header.index(field)])
            lines[i] = "\t".join(cells)
    sheet.write_text("\n".join(lines) + "\n")


def test_a_rows_sync_index_reruns_that_sequence_from_sync_views_on(demo_run, tmp_path):
    workdir = _finished_copy(demo_run, tmp_path / "run")
    assert planned(workdir) == {}
    sheet = workdir / "data/sequences.tsv"
    # Another sequence's row (not processed here) changes nothing of this one.
    row = sheet.read_text().splitlines()[1].split("\t")
    sheet.write_text(sheet.read_text() + "\t".join(["demo", "seq9", *row[2:]]) + "\n")
    _set_cell(sheet, "demo", "seq9", "v2_start", lambda cell: str(int(cell) + 1))
    assert planned(workdir) == {}

    _set_cell(sheet, "demo", "seq0", "v2_start", lambda cell: str(int(cell) + 1))
    jobs = planned(workdir)
    assert _params_changed(jobs) == {"sync_views"}
    assert set(jobs) == set(planned(_finished_copy(demo_run, tmp_path / "forced"), "--forcerun", "sync_views"))
    assert not {rule for rule, _ in jobs} & {
        "scene_tsdf",
        "scene_eval",
        "register_views",
        "keypoints_2d",
        "view_frames",
        "demo_capture",
    }


def test_a_config_key_reruns_the_rules_that_read_it(demo_run, tmp_path):
    workdir = _finished_copy(demo_run, tmp_path / "run")
    config = tiny_config()
    config["refine"]["human_weight"] = 0.2
    write_config(workdir, config)
    jobs = planned(workdir)
    assert _params_changed(jobs) == {"refine_cameras"}  # register_views reads the section's other keys
    assert set(jobs) == set(planned(_finished_copy(demo_run, tmp_path / "forced"), "--forcerun", "refine_cameras"))


def test_a_package_change_reruns_the_rules_whose_scripts_import_it(demo_run, tmp_path):
    """A copy of the workflow with one statement added to capture4d/human/fit.py plans fit_body
    and what follows; a comment alone plans nothing."""
    source = tmp_path / "workflow"
    source.mkdir()
    for name in ("Snakefile", "rules", "scripts", "capture4d", "schemas", "envs", "report"):
        copy = shutil.copytree if (ROOT / name).is_dir() else shutil.copy2
        copy(
            ROOT / name,
            source / name,
            **({"ignore": shutil.ignore_patterns("__pycache__")} if (ROOT / name).is_dir() else {}),
        )
    workdir = _finished_copy(demo_run, tmp_path / "run")
    fit = source / "capture4d/human/fit.py"
    fit.write_text(fit.read_text() + "\n# a comment is not code\n")
    assert planned(workdir, snakefile=source / "Snakefile") == {}

    fit.write_text(fit.read_text() + "\nCHANGED = True\n")
    jobs = planned(workdir, snakefile=source / "Snakefile")
    assert _params_changed(jobs) == {"fit_body"}
    assert set(jobs) == set(planned(_finished_copy(demo_run, tmp_path / "forced"), "--forcerun", "fit_body"))
    assert not {rule for rule, _ in jobs} & {
        "scene_tsdf",
        "scene_mesh",
        "scene_colmap",
        "export_scene",
        "scene_eval",
        "triangulate",
    }
