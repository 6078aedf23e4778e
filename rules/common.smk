# Configuration checks, the list of scenes and sequences, and path helpers.
from pathlib import Path

from capture4d.config import check_config
from capture4d.demo.names import demo_rows
from capture4d.io import InputError
from capture4d.scene.frames import CANONICAL, NERFSTUDIO
from capture4d.sheet import read_sequences
from capture4d.views import VIEWS

try:
    check_config(config, "config (config.yaml merged with --config/--configfile)")
except InputError as err:
    raise WorkflowError(str(err)) from None

DATA = config["data_root"]
TRUTH = config["truth_root"]
DEMO = config["demo"]
VERSION = "0.1.0"
CONTAINER = f"docker://capture4d/{{}}:{VERSION}"  # built from containers/*.Dockerfile

wildcard_constraints:
    scene=r"[A-Za-z0-9_.-]+",
    sequence=r"[A-Za-z0-9_.-]+",
    view=r"v1|v2",


def _sheet_rows():
    """(scene, sequence) pairs to process; the demo's are known before it is generated."""
    if DEMO["enabled"]:
        return demo_rows(DEMO["scene"], DEMO["sequence"], DEMO["scenes"], DEMO["sequences"])
    try:
        rows = read_sequences(config["sequences"])
    except InputError as err:
        raise WorkflowError(str(err)) from None
    return [(row["scene"], row["sequence"]) for row in rows if not row["failed"]]


SEQUENCES = _sheet_rows()
SCENES = sorted({scene for scene, _ in SEQUENCES})


def is_demo(scene):
    return DEMO["enabled"] and scene in SCENES


def has_truth(scene):
    if not TRUTH:
        return False
    return is_demo(scene) or Path(TRUTH, scene, "scene_mesh.ply").is_file()


def scan_manifest(wildcards):
    """The scan's manifest: canonical cameras.json, or nerfstudio's transforms.json."""
    folder = Path(DATA, wildcards.scene, "scene")
    if is_demo(wildcards.scene) or (folder / CANONICAL).is_file():
        return str(folder / CANONICAL)
    if (folder / NERFSTUDIO).is_file():
        return str(folder / NERFSTUDIO)
    raise WorkflowError(f"{folder} (scene {wildcards.scene!r}): no {CANONICAL} or {NERFSTUDIO} in the scan folder")


def view_input(name):
    """A file of a phone's recording folder, as an input function."""
    return lambda wildcards: f"{DATA}/{wildcards.scene}/{wildcards.sequence}/{wildcards.view}/{name}"


def keypoints_inputs(wildcards):
    """The detector reads the frames, an import the recording's keypoint files, and the
    simulated detector the ground truth."""
    base = f"results/{wildcards.scene}/{wildcards.sequence}"
    inputs = {"view": f"{base}/{wildcards.view}/view.json", "sync": f"{base}/sync.json"}
    if config["keypoints"]["backend"] == "simulated":
        truth = f"{TRUTH}/{wildcards.scene}"
        inputs.update(truth_body=f"{truth}/{wildcards.sequence}/body.npz",
                      truth_cameras=f"{truth}/{wildcards.sequence}/cameras_{wildcards.view}.npz",
                      truth_scene=f"{truth}/scene_mesh.ply")
    elif config["keypoints"]["backend"] == "import":
        inputs["recording"] = f"{DATA}/{wildcards.scene}/{wildcards.sequence}/{wildcards.view}/intrinsics.json"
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
