# Configuration checks, the list of scenes and sequences, and path helpers.
import inspect
import os
import re
import sys
from pathlib import Path

import yaml
from snakemake.common.tbdstring import TBDString
from snakemake.common import overwrite_function_params
from snakemake.utils import update_config

from capture4d.config import check_config, typed_overrides, value_source
from capture4d.demo.names import demo_rows
from capture4d.io import InputError
from capture4d.keypoints.imported import keypoint_files
from capture4d.provenance import fingerprint
from capture4d.scene.frames import CANONICAL, NERFSTUDIO
from capture4d.sheet import read_markers, read_sequences, scene_is_indoor
from capture4d.views import VIEWS
from capture4d.views.frames import VIDEO_NAMES
from capture4d.views.spectacular import CALIBRATION, LOG, VIDEOS, is_recording


def _check_config():
    """Give --config's nested values their types, then validate; an error names the file (or
    --config) that set the bad value."""
    overrides = typed_overrides(workflow.config_settings.config)
    update_config(config, overrides)
    try:
        check_config(config, "config")
    except InputError as err:
        files = dict.fromkeys(os.path.relpath(path) for path in ["config.yaml", *workflow.config_settings.configfiles])
        sources = [(path, yaml.safe_load(Path(path).read_text()) or {}) for path in files if Path(path).is_file()]
        sources += [("--config", overrides)] if overrides else []
        source = value_source(getattr(err, "field", ()), sources) or "config"
        merged = ", ".join(name for name, _ in sources)
        raise WorkflowError(str(err).replace("config, field", f"{source} (config merged from {merged}), field", 1)) from None


_check_config()


def _check_lock():
    """A dry run only warns about a lock and may then say "Nothing to be done": after a killed
    run that is wrong, so a dry run in a locked directory stops with the way to resume. (Whether
    this is a dry run is not known to the Snakefile yet: the command line says.)"""
    locks = Path(".snakemake", "locks")
    dry = any(arg in ("--dry-run", "--dryrun") or re.fullmatch(r"-[A-Za-z]*n[A-Za-z]*", arg) for arg in sys.argv[1:])
    if dry and locks.is_dir() and any(locks.iterdir()):
        raise WorkflowError(f"{locks.resolve()}: the directory is locked by a running or a killed snakemake; if "
                            "none is running: snakemake --unlock, then snakemake --cores N --rerun-incomplete")


_check_lock()

DATA = config["data_root"]
TRUTH = config["truth_root"]
DEMO = config["demo"]
VERSION = "0.1.0"
CONTAINER = f"docker://capture4d/{{}}:{VERSION}"  # built from containers/*.Dockerfile

NAME = r"[A-Za-z0-9_][A-Za-z0-9_.-]*"  # one path component, not hidden, never "." or ".." (as the schemas)

wildcard_constraints:
    scene=NAME,
    sequence=NAME,
    view=r"v1|v2",


def _inside_results(scene, sequence):
    results = Path("results").resolve()
    if not (results / scene / sequence).resolve().is_relative_to(results):
        raise WorkflowError(f"{config['sequences']} (scene {scene!r}, sequence {sequence!r}): outputs would "
                            f"leave {results}")


# The sheet is read here, not by the rules: each rule gets its own row's cells as params, so
# that editing one row re-runs only what that row feeds (Snakemake's params trigger), and no rule
# has the sheet as an input. A user's sheet is read once, as the workflow is parsed. The demo's
# sheet is written by demo_capture, and each rule that reads cells runs after it. Snakemake
# evaluates a job's params again just before the job runs ("because they might still contain
# TBDs or old values from before files have been regenerated", snakemake/scheduling), so such a
# job reads the sheet demo_capture has just written; until it exists (a first or dry run), the
# params are Snakemake's <TBD> placeholder. When demo_capture re-runs, everything after it does.
# _SHEET holds the rows of the version of the file read last.
_SHEET = {}


def sheet_rows():
    """The sheet's rows by (scene, sequence), typed and validated (capture4d.sheet); None for a
    demo's sheet not written yet."""
    path = Path(config["sequences"])
    if DEMO["enabled"] and not path.is_file():
        return None
    try:
        stat = path.stat()
        version = (stat.st_mtime_ns, stat.st_size)
        if _SHEET.get("version") != version:
            rows = read_sequences(path)
            _SHEET.update(version=version, rows={(row["scene"], row["sequence"]): row for row in rows})
    except (InputError, FileNotFoundError) as err:
        raise WorkflowError(str(err) if isinstance(err, InputError) else f"{path}: file not found") from None
    return _SHEET["rows"]


def sheet_param(value):
    """Param function: ``value(rows, wildcards)`` of the sheet's rows, or the placeholder before the
    demo's sheet is written."""
    def param(wildcards):
        rows = sheet_rows()
        return TBDString() if rows is None else value(rows, wildcards)
    return param


def _row(rows, wildcards):
    row = rows.get((wildcards.scene, wildcards.sequence))
    if row is None:
        raise WorkflowError(f"{config['sequences']}: no row for scene {wildcards.scene!r}, "
                            f"sequence {wildcards.sequence!r}")
    return row


def sheet_cells(*fields):
    """Param: the sequence's cells of the sheet in columns ``fields`` (one: the cell itself)."""
    if len(fields) == 1:
        return sheet_param(lambda rows, w: _row(rows, w)[fields[0]])
    return sheet_param(lambda rows, w: {field: _row(rows, w)[field] for field in fields})


def _indoor(rows, wildcards):
    try:
        return scene_is_indoor(config["sequences"], wildcards.scene, list(rows.values()))
    except InputError as err:
        raise WorkflowError(str(err)) from None


# Params: whether the scene is indoor (its sequences' rows must agree), and its TSDF's depth truncation.
scene_indoor = sheet_param(_indoor)
depth_trunc_m = sheet_param(lambda rows, w: config["scene"]["tsdf"]["depth_trunc_indoor_m" if _indoor(rows, w)
                                                                    else "depth_trunc_outdoor_m"])
# Param: the sequences the sheet marks as failed.
sheet_failed = sheet_param(lambda rows, w: [key for key, row in rows.items() if row["failed"]])


def code(script):
    """Param: a fingerprint of the package code that scripts/``script`` imports, so that a change to
    that code re-runs the rule (Snakemake's code trigger sees the script alone; capture4d.provenance)."""
    return fingerprint(Path(workflow.basedir, "scripts", script))


def _sheet_rows():
    """(scene, sequence) pairs to process; the demo's are known before it is generated. The sheet and
    markers.tsv are checked here, before anything runs."""
    if DEMO["enabled"]:
        return demo_rows(DEMO["scene"], DEMO["sequence"], DEMO["scenes"], DEMO["sequences"])
    rows = sheet_rows().values()
    try:
        if Path(config["markers"]).is_file():
            read_markers(config["markers"])
    except InputError as err:
        raise WorkflowError(str(err)) from None
    pairs = [(row["scene"], row["sequence"]) for row in rows if not row["failed"]]
    for scene, sequence in pairs:
        _inside_results(scene, sequence)
    return pairs


SEQUENCES = _sheet_rows()
SCENES = sorted({scene for scene, _ in SEQUENCES})


def is_demo(scene):
    return DEMO["enabled"] and scene in SCENES


def has_truth(scene):
    if not TRUTH:
        return False
    return is_demo(scene) or Path(TRUTH, scene, "scene_mesh.ply").is_file()


def scan_manifest(wildcards):
    """The scan's manifest: canonical cameras.json, or nerfstudio's transforms.json; none when the
    folder has neither, so that scene_frames fails for this scene alone (named in its log)."""
    folder = Path(DATA, wildcards.scene, "scene")
    if is_demo(wildcards.scene) or (folder / CANONICAL).is_file():
        return str(folder / CANONICAL)
    if (folder / NERFSTUDIO).is_file():
        return str(folder / NERFSTUDIO)
    return []


RECORDING = {"intrinsics": "intrinsics.json", "trajectory": "trajectory.json"}


def phone_folder(scene, sequence, view):
    return f"{DATA}/{scene}/{sequence}/{view}"


def has_recording(scene, sequence, view):
    """The phone's folder holds a SpectacularAI recording and no canonical trajectory.json."""
    if is_demo(scene):
        return DEMO["phone_format"] == "spectacular"
    folder = Path(phone_folder(scene, sequence, view))
    return is_recording(folder) and not (folder / "trajectory.json").is_file()


def view_folder(scene, sequence, view):
    """A view's canonical recording: the phone's folder, or what view_ingest made of its SpectacularAI recording."""
    if has_recording(scene, sequence, view):
        return f"results/{scene}/{sequence}/{view}/recording"
    return phone_folder(scene, sequence, view)


def recording_files(scene, sequence, view):
    """A phone's recording files that exist (the frames: images/ or a video), by role. A missing
    one is left out, so that check_recording fails for this sequence alone rather than the DAG
    for all; the demo's are all there once it is generated, view_ingest's once it has run."""
    folder = Path(view_folder(scene, sequence, view))
    if has_recording(scene, sequence, view):
        return {**{role: str(folder / name) for role, name in RECORDING.items()}, "frames": str(folder / "video.mp4")}
    if is_demo(scene):
        return {role: str(folder / name) for role, name in RECORDING.items()}
    files = {role: str(folder / name) for role, name in RECORDING.items() if (folder / name).is_file()}
    sources = [name for name in ("images", *VIDEO_NAMES) if (folder / name).exists()]
    if sources:
        files["frames"] = str(folder / sources[0])
    return files


def missing_recording(scene, sequence):
    """What check_recording will miss, known before anything runs: [] when all is there."""
    if is_demo(scene):
        return []
    missing = []
    for view in VIEWS:
        if has_recording(scene, sequence, view):
            continue  # view_ingest checks the recording's own files
        files = recording_files(scene, sequence, view)
        missing += [f"{DATA}/{scene}/{sequence}/{view}/{name}" for role, name in RECORDING.items() if role not in files]
        if "frames" not in files:
            missing.append(f"{DATA}/{scene}/{sequence}/{view}/images (or a video)")
    return missing


def recording_inputs(wildcards):
    """A SpectacularAI recording's files: the frame and IMU log, the calibration, the video."""
    folder = Path(phone_folder(wildcards.scene, wildcards.sequence, wildcards.view))
    video = next((name for name in VIDEOS if (folder / name).is_file()), "data.mp4" if is_demo(wildcards.scene) else None)
    if video is None:
        raise WorkflowError(f"{folder} (scene {wildcards.scene!r}, sequence {wildcards.sequence!r}): a SpectacularAI "
                            f"recording ({LOG}) without its video ({', '.join(VIDEOS)})")
    return {"log": str(folder / LOG), "calibration": str(folder / CALIBRATION), "video": str(folder / video)}


def view_inputs(*roles):
    """Input function: the checked recording of a view and its files in ``roles`` that exist."""
    def inputs(wildcards):
        files = recording_files(wildcards.scene, wildcards.sequence, wildcards.view)
        return {"checked": f"results/{wildcards.scene}/{wildcards.sequence}/recording.json",
                **{role: files[role] for role in roles if role in files}}
    return inputs


def failures(scene, sequence):
    """Why a sequence did not finish, as far as is known now: its missing recording files, else the
    one-line message of every stage of the scene or the sequence whose last run failed."""
    missing = missing_recording(scene, sequence)
    if missing:
        return [f"missing {', '.join(missing)}"]
    records = sorted(Path("logs", scene).glob("*.failed")) + sorted(Path("logs", scene, sequence).rglob("*.failed"))
    return [f"{path.relative_to('logs').with_suffix('')}: {path.read_text().strip()}" for path in records]


def keypoints_inputs(wildcards):
    """The detector reads the frames, an import the recording's keypoint files, and the
    simulated detector the ground truth (when the performance starts in the view, too)."""
    base = f"results/{wildcards.scene}/{wildcards.sequence}"
    inputs = {"view": f"{base}/{wildcards.view}/view.json"}
    if config["keypoints"]["backend"] == "simulated":
        truth = f"{TRUTH}/{wildcards.scene}"
        inputs.update(truth_body=f"{truth}/{wildcards.sequence}/body.npz",
                      truth_cameras=f"{truth}/{wildcards.sequence}/cameras_{wildcards.view}.npz",
                      truth_sync=f"{truth}/{wildcards.sequence}/sync.json",
                      truth_scene=f"{truth}/scene_mesh.ply")
    elif config["keypoints"]["backend"] == "import":
        view_dir = Path(phone_folder(wildcards.scene, wildcards.sequence, wildcards.view))
        # the intrinsics of the recorded frames: the phone's, or view_ingest's of its SpectacularAI recording
        inputs["recording"] = str(Path(view_folder(wildcards.scene, wildcards.sequence, wildcards.view)) / "intrinsics.json")
        try:  # the keypoint files themselves, so that replacing one re-runs the import
            inputs["imported"] = [str(f) for f in keypoint_files(view_dir, f"scene {wildcards.scene!r}")]
        except InputError:  # none there: a missing input of this sequence, not a stop for every sequence
            inputs["imported"] = str(view_dir / "keypoints")
    else:
        inputs["frames"] = f"{base}/{wildcards.view}/frames"
    return inputs


def marker_inputs(wildcards):
    """The scan's detected markers, and the user's markers.tsv when there is one (it wins)."""
    inputs = {"detected_markers": f"results/{wildcards.scene}/scene/markers.tsv"}
    if Path(config["markers"]).is_file():
        inputs["markers"] = config["markers"]
    return inputs


def truth_marker_inputs(wildcards):
    """Detected and true markers, for scenes whose ground truth has them."""
    truth = f"{TRUTH}/{wildcards.scene}/markers.tsv"
    if not (is_demo(wildcards.scene) or Path(truth).is_file()):
        return {}
    return {"markers": f"results/{wildcards.scene}/scene/markers.tsv", "truth_markers": truth}


def finished():
    """The sequences not known to have failed (see failures): the statistics run over these."""
    return [(scene, sequence) for scene, sequence in SEQUENCES if not failures(scene, sequence)]


def sequence_targets():
    targets = []
    for scene, sequence in SEQUENCES:
        base = f"results/{scene}/{sequence}"
        targets += [f"{base}/sync.json", f"{base}/body_aligned.npz", f"{base}/contact.json", f"{base}/sim/replay.json"]
        if has_truth(scene):
            targets.append(f"{base}/eval.json")
    return targets


def scene_targets():
    targets = []
    for scene in SCENES:
        base = f"results/{scene}/scene"
        targets += [f"{base}/mesh.ply", f"{base}/heightmap.npz", f"{base}/sparse", f"{base}/markers.tsv",
                    f"results/{scene}/sim/scene.xml"]
        if has_truth(scene):
            targets.append(f"{base}/eval.json")
    return targets


def read_signatures_once():
    """Snakemake reads an input, params or resources function's signature at each of its
    evaluations (several per job); given once here, after every rule is defined."""
    for step in workflow.rules:
        for item in [*step.input, *step.params, *step.resources.values()]:
            function = getattr(item, "callable", None) or getattr(getattr(item, "_file", None), "callable", None)
            function = function or (item if callable(item) else None)
            if function is not None:
                overwrite_function_params(function, inspect.signature(function).parameters)
