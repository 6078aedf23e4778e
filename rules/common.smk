# The configuration and the sheet, read once as the workflow is parsed; what each rule reads.
import json
import os
from pathlib import Path

import yaml
from snakemake.utils import update_config

from capture4d import settings as S
from capture4d.config import check_config, typed_overrides, value_source
from capture4d.demo.names import demo_rows
from capture4d.io import InputError
from capture4d.keypoints.imported import keypoint_files
from capture4d.provenance import fingerprint
from capture4d.scene.frames import CANONICAL, NERFSTUDIO
from capture4d.sheet import read_markers, read_sequences, rows_by_sequence, scene_is_indoor, sequence_row
from capture4d.views import VIEWS
from capture4d.views.frames import VIDEO_NAMES
from capture4d.views.spectacular import CALIBRATION, LOG, VIDEOS, is_recording


def _check_config():
    """Give --config's nested values their types, fill in the schema's defaults, then validate; an
    error names the file (or --config) that set the bad value."""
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


def settings(cls):
    """Param: the settings dataclass ``cls`` of a rule (capture4d.settings), built from the configuration."""
    return S.as_params(S.from_config(cls, config))


WORKFLOW = S.from_config(S.Workflow, config)
DATA, TRUTH = WORKFLOW.data_root, WORKFLOW.truth_root
DEMO = S.from_config(S.DemoCapture, config)
VERSION = "0.1.0"
CONTAINER = f"docker://capture4d/{{}}:{VERSION}"  # built from containers/*.Dockerfile

NAME = r"[A-Za-z0-9_][A-Za-z0-9_.-]*"  # one path component, not hidden, never "." or ".." (as the schemas)

wildcard_constraints:
    scene=NAME,
    sequence=NAME,
    view=r"v1|v2",


def code(script):
    """Param: a fingerprint of the package code that scripts/``script`` imports, so that a change to
    that code re-runs the rule (Snakemake's code trigger sees the script alone; capture4d.provenance)."""
    return fingerprint(Path(workflow.basedir, "scripts", script))


def _user_sheet():
    """A user's sheet, read and validated once; its markers.tsv checked too. Each rule gets its own
    row's cells as params, not the sheet as an input: editing one row re-runs only what it feeds."""
    try:
        rows = rows_by_sequence(read_sequences(WORKFLOW.sequences))
        if Path(WORKFLOW.markers).is_file():
            read_markers(WORKFLOW.markers)
    except InputError as err:
        raise WorkflowError(str(err)) from None
    results = Path("results").resolve()
    for scene, sequence in rows:
        if not (results / scene / sequence).resolve().is_relative_to(results):
            raise WorkflowError(f"{WORKFLOW.sequences} (scene {scene!r}, sequence {sequence!r}): outputs would "
                                f"leave {results}")
    return rows


def _demo_is_current():
    """The demo in data_root was generated from these settings by this code (its manifest, written
    last, says so): its sheet and recordings can be read as the workflow is parsed."""
    try:
        manifest = json.loads(Path(DEMO_MANIFEST).read_text())
    except (OSError, ValueError):
        return False
    return manifest.get("settings") == S.as_params(DEMO) and manifest.get("code") == code("demo_capture.py")


# The demo's sheet and recordings are written by the checkpoint demo_capture (rules/demo.smk); its
# sequences are known before, from its settings. Once it has written them (and its settings and code
# are those it was written with) they are read as a user's are. Until then a rule whose params read
# the sheet or look into the data waits for the checkpoint, and has the demo's manifest, the
# checkpoint's target, as an input (SHEET_INPUT), as Snakemake asks of such params. The sheet itself
# is no rule's input, so that editing one of its rows re-runs only what that row feeds.
DEMO_MANIFEST = f"{DATA}/demo.json"
DEMO_WRITTEN = WORKFLOW.demo and _demo_is_current()
SHEET = _user_sheet() if not WORKFLOW.demo or DEMO_WRITTEN else None
SHEET_INPUT = [DEMO_MANIFEST] if WORKFLOW.demo else []
if WORKFLOW.demo:
    SEQUENCES = demo_rows(DEMO.scene, DEMO.sequence, DEMO.scenes, DEMO.sequences)
else:
    SEQUENCES = [key for key, row in SHEET.items() if not row["failed"]]
SCENES = sorted({scene for scene, _ in SEQUENCES})


def data_written():
    """Before anything looks into data_root: the demo's data is there once demo_capture has run."""
    if WORKFLOW.demo and not DEMO_WRITTEN:
        checkpoints.demo_capture.get()


def sheet_rows():
    """The sheet's rows by (scene, sequence)."""
    if SHEET is None:
        data_written()
        return rows_by_sequence(read_sequences(WORKFLOW.sequences))
    return SHEET


def sheet_cells(*fields):
    """Param: the sequence's cells of the sheet in columns ``fields`` (one: the cell itself)."""
    def cells(wildcards):
        try:
            row = sequence_row(sheet_rows(), WORKFLOW.sequences, wildcards.scene, wildcards.sequence)
        except InputError as err:
            raise WorkflowError(str(err)) from None
        return row[fields[0]] if len(fields) == 1 else {field: row[field] for field in fields}
    return cells


def sheet_indoor(wildcards):
    """Param: whether the scene is indoor (its sequences' rows must agree)."""
    try:
        return scene_is_indoor(WORKFLOW.sequences, wildcards.scene, list(sheet_rows().values()))
    except InputError as err:
        raise WorkflowError(str(err)) from None


def sheet_failed(wildcards):
    """Param: the sequences the sheet marks as failed."""
    return [key for key, row in sheet_rows().items() if row["failed"]]


def has_truth(scene):
    """Ground truth exists for the scene: the demo's, or a synthetic capture's under truth_root."""
    return bool(TRUTH) and (WORKFLOW.demo or Path(TRUTH, scene, "scene_mesh.ply").is_file())


def scan_manifest(wildcards):
    """The scan's manifest: canonical cameras.json, or nerfstudio's transforms.json; none when the
    folder has neither, so that scene_frames fails for this scene alone (named in its log)."""
    data_written()
    folder = Path(DATA, wildcards.scene, "scene")
    for name in (CANONICAL, NERFSTUDIO):
        if (folder / name).is_file():
            return str(folder / name)
    return []


RECORDING = {"intrinsics": "intrinsics.json", "trajectory": "trajectory.json"}


def phone_folder(scene, sequence, view):
    return f"{DATA}/{scene}/{sequence}/{view}"


def has_recording(scene, sequence, view):
    """The phone's folder holds a SpectacularAI recording and no canonical trajectory.json."""
    folder = Path(phone_folder(scene, sequence, view))
    return is_recording(folder) and not (folder / "trajectory.json").is_file()


def view_folder(scene, sequence, view):
    """A view's canonical recording: the phone's folder, or what view_ingest made of its SpectacularAI recording."""
    data_written()
    if has_recording(scene, sequence, view):
        return f"results/{scene}/{sequence}/{view}/recording"
    return phone_folder(scene, sequence, view)


def recording_files(scene, sequence, view):
    """A phone's recording files that exist (the frames: images/ or a video), by role. A missing
    one is left out, so that check_recording fails for this sequence alone rather than the DAG
    for all; view_ingest's are there once it has run."""
    folder = Path(view_folder(scene, sequence, view))
    if has_recording(scene, sequence, view):
        return {**{role: str(folder / name) for role, name in RECORDING.items()}, "frames": str(folder / "video.mp4")}
    files = {role: str(folder / name) for role, name in RECORDING.items() if (folder / name).is_file()}
    sources = [name for name in ("images", *VIDEO_NAMES) if (folder / name).exists()]
    if sources:
        files["frames"] = str(folder / sources[0])
    return files


def missing_recording(scene, sequence):
    """What check_recording will miss, known before anything runs: [] when all is there."""
    missing = []
    for view in VIEWS:
        files = recording_files(scene, sequence, view)
        if has_recording(scene, sequence, view):
            continue  # view_ingest checks the recording's own files
        missing += [f"{DATA}/{scene}/{sequence}/{view}/{name}" for role, name in RECORDING.items() if role not in files]
        if "frames" not in files:
            missing.append(f"{DATA}/{scene}/{sequence}/{view}/images (or a video)")
    return missing


def recording_inputs(wildcards):
    """A SpectacularAI recording's files: the frame and IMU log, the calibration, the video."""
    data_written()
    folder = Path(phone_folder(wildcards.scene, wildcards.sequence, wildcards.view))
    video = next((name for name in VIDEOS if (folder / name).is_file()), None)
    if video is None:
        raise WorkflowError(f"{folder} (scene {wildcards.scene!r}, sequence {wildcards.sequence!r}): a SpectacularAI "
                            f"recording ({LOG}) without its video ({', '.join(VIDEOS)})")
    return {"log": str(folder / LOG), "calibration": str(folder / CALIBRATION), "video": str(folder / video)}


def view_inputs(*roles):
    """Input function: a view's recording files in ``roles`` that exist."""
    def inputs(wildcards):
        files = recording_files(wildcards.scene, wildcards.sequence, wildcards.view)
        return {role: files[role] for role in roles if role in files}
    return inputs


def failures(scene, sequence):
    """Why a sequence did not finish, as far as is known now: its missing recording files, else the
    one-line message of every stage of the scene or the sequence whose last run failed."""
    missing = missing_recording(scene, sequence)
    if missing:
        return [f"missing {', '.join(missing)}"]
    records = sorted(Path("logs", scene).glob("*.failed")) + sorted(Path("logs", scene, sequence).rglob("*.failed"))
    return [f"{path.relative_to('logs').with_suffix('')}: {path.read_text().strip()}" for path in records]


def finished():
    """The sequences not known to have failed (see failures): the statistics run over these."""
    return [(scene, sequence) for scene, sequence in SEQUENCES if not failures(scene, sequence)]


def truth_marker_inputs(wildcards):
    """Detected and true markers, for scenes whose ground truth has them."""
    truth = f"{TRUTH}/{wildcards.scene}/markers.tsv"
    if not (WORKFLOW.demo or Path(truth).is_file()):
        return {}
    return {"markers": f"results/{wildcards.scene}/scene/markers.tsv", "truth_markers": truth}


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


# The inputs whose files depend on the configuration: the detector, the markers, the monocular branch.
KEYPOINTS = S.from_config(S.KeypointDetector, config)


def keypoints_inputs(wildcards):
    """The detector reads the frames, an import the recording's keypoint files, and the
    simulated detector the ground truth (when the performance starts in the view, too)."""
    base = f"results/{wildcards.scene}/{wildcards.sequence}"
    inputs = {"view": f"{base}/{wildcards.view}/view.json"}
    if KEYPOINTS.backend == "simulated":
        truth = f"{TRUTH}/{wildcards.scene}"
        inputs.update(truth_body=f"{truth}/{wildcards.sequence}/body.npz",
                      truth_cameras=f"{truth}/{wildcards.sequence}/cameras_{wildcards.view}.npz",
                      truth_sync=f"{truth}/{wildcards.sequence}/sync.json",
                      truth_scene=f"{truth}/scene_mesh.ply")
    elif KEYPOINTS.backend == "import":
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


FIT = S.from_config(S.FitBody, config)


def marker_inputs(wildcards):
    """The scan's detected markers, and the user's markers.tsv when there is one (it wins)."""
    inputs = {"detected_markers": f"results/{wildcards.scene}/scene/markers.tsv"}
    if Path(WORKFLOW.markers).is_file():
        inputs["markers"] = WORKFLOW.markers
    return inputs


def monocular_evaluation(wildcards):
    """For the evaluate rule: the monocular evaluation to set beside the two-view one, when enabled."""
    if not WORKFLOW.mono:
        return {}
    return {"monocular": f"results/{wildcards.scene}/{wildcards.sequence}/mono/{WORKFLOW.mono_view}/eval.json"}


MONO_SCENE = S.from_config(S.MonoScene, config)
MONO_HUMAN = S.from_config(S.MonoHuman, config)


def mono_scene_inputs(wildcards):
    """The built-in backend reads the view's frames and person masks; import a GPU run's chunk files."""
    base = f"results/{wildcards.scene}/{wildcards.sequence}"
    inputs = {"view": f"{base}/{wildcards.view}/view.json", "sync": f"{base}/sync.json"}
    if MONO_SCENE.backend == "import":
        data_written()
        folder = Path(phone_folder(wildcards.scene, wildcards.sequence, wildcards.view), "mono")
        inputs["imported"] = sorted(str(p) for p in folder.glob("chunk_*.npz")) or str(folder / "chunk_000.npz")
    else:
        inputs.update(frames=f"{base}/{wildcards.view}/frames", keypoints=f"{base}/{wildcards.view}/keypoints.npz")
    return inputs


def mono_human_inputs(wildcards):
    base = f"results/{wildcards.scene}/{wildcards.sequence}"
    inputs = {"view": f"{base}/{wildcards.view}/view.json", "sync": f"{base}/sync.json"}
    if MONO_HUMAN.backend == "import":
        inputs["imported"] = f"{phone_folder(wildcards.scene, wildcards.sequence, wildcards.view)}/mono/human.npz"
    else:
        inputs["keypoints"] = f"{base}/{wildcards.view}/keypoints.npz"
    return inputs


def mono_targets():
    """The monocular result of every sequence (and its evaluation where ground truth exists): the
    target mono_all, which builds them whether or not mono.enabled puts them beside eval.json."""
    targets = []
    for scene, sequence in SEQUENCES:
        base = f"results/{scene}/{sequence}/mono/{WORKFLOW.mono_view}"
        targets += [f"{base}/body.npz", f"{base}/cameras.npz", f"{base}/mono.json"]
        if has_truth(scene):
            targets.append(f"{base}/eval.json")
    return targets
