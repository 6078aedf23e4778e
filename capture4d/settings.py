"""Each rule's settings: a typed dataclass per rule, built from the configuration in one way.

A dataclass's fields are keys of its config ``SECTION`` (a dotted path into
``schemas/config.schema.yaml``, which gives each key's type, default and meaning), unless a
field names its own key with ``key()``; a field whose type is a dataclass is that
dataclass's section. The workflow builds a rule's settings as it is parsed
(``from_config``) and hands them to the rule as its one ``settings`` param
(``as_params``), so a key re-runs exactly the rules whose settings hold it; the rule's
script builds the same dataclass from that param (``from_params``). This module names
every key a stage reads, and nothing else does.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, is_dataclass
from functools import cache
from typing import Any, ClassVar, Literal, TypeVar, get_type_hints

from .config import fill_defaults
from .schema import load_schema

T = TypeVar("T")


def key(path: str) -> Any:
    """A field that is the config key ``path`` (dotted), outside its dataclass's section."""
    return field(metadata={"key": path})


def key_path(cls: type, name: str) -> str:
    """The dotted config key of ``cls``'s field ``name``."""
    found = next(f for f in fields(cls) if f.name == name)
    return found.metadata.get("key") or f"{cls.SECTION}.{name}".lstrip(".")  # type: ignore[attr-defined]


def _lookup(config: dict, path: str) -> Any:
    node: Any = config
    for part in path.split("."):
        node = node[part]
    return node


def _is_section(hint: Any) -> bool:
    return isinstance(hint, type) and is_dataclass(hint)


def from_config(cls: type[T], config: dict) -> T:
    """The settings ``cls`` from the whole configuration (defaults filled in, validated)."""
    hints: dict[str, Any] = get_type_hints(cls)
    values = {}
    for f in fields(cls):  # type: ignore[arg-type]
        hint = hints[f.name]
        values[f.name] = from_config(hint, config) if _is_section(hint) else _lookup(config, key_path(cls, f.name))
    return cls(**values)


def as_params(settings: Any) -> dict:
    """The settings as a rule's param: plain values, which Snakemake compares between runs."""
    return asdict(settings)


def from_params(cls: type[T], params: dict) -> T:
    """The settings ``cls`` from a rule's ``settings`` param (``as_params``)."""
    hints: dict[str, Any] = get_type_hints(cls)
    values = {}
    for f in fields(cls):  # type: ignore[arg-type]
        hint = hints[f.name]
        values[f.name] = from_params(hint, params[f.name]) if _is_section(hint) else params[f.name]
    return cls(**values)


@cache
def _defaults() -> dict:
    schema = load_schema("config.schema.yaml")
    values: dict = {"demo": {}}
    fill_defaults(values, schema, schema)
    return values


def defaults(cls: type[T]) -> T:
    """The settings ``cls`` at the schema's defaults (for tests, benchmarks and library use)."""
    return from_config(cls, _defaults())


# --- shared sections


@dataclass(frozen=True)
class BodyModel:
    SECTION: ClassVar[str] = "body_model"
    path: str


@dataclass(frozen=True)
class DepthTruncation:
    SECTION: ClassVar[str] = "scene.tsdf"
    depth_trunc_indoor_m: float
    depth_trunc_outdoor_m: float

    def for_scene(self, indoor: bool) -> float:
        return self.depth_trunc_indoor_m if indoor else self.depth_trunc_outdoor_m


@dataclass(frozen=True)
class Stance:
    SECTION: ClassVar[str] = "fit.stance"
    speed_on: float
    speed_off: float
    height_on: float
    height_off: float
    smooth_s: float
    min_s: float


# --- the workflow itself


@dataclass(frozen=True)
class Workflow:
    """What shapes the DAG: where inputs and ground truth lie, and which optional branches run."""

    SECTION: ClassVar[str] = ""
    data_root: str
    sequences: str
    markers: str
    truth_root: str
    demo: bool = key("demo.enabled")
    mono: bool = key("mono.enabled")
    mono_view: Literal["v1", "v2"] = key("mono.view")


@dataclass(frozen=True)
class DemoCapture:
    SECTION: ClassVar[str] = "demo"
    scene: str
    sequence: str
    seed: int
    scan_frames: int
    duration_s: float | None
    phone_format: Literal["canonical", "spectacular"]
    scenes: int
    sequences: int


# --- scene


@dataclass(frozen=True)
class SceneColmap:
    SECTION: ClassVar[str] = "scene.colmap"
    matcher: Literal["exhaustive", "sequential", "covisible"]
    sequential_overlap: int
    min_overlap: float
    max_features: int
    first_octave: Literal[-1, 0]
    min_points_per_image: int


@dataclass(frozen=True)
class SceneTsdf:
    SECTION: ClassVar[str] = "scene.tsdf"
    voxel_m: float
    sdf_trunc_m: float
    depth: DepthTruncation


@dataclass(frozen=True)
class MeshCleanup:
    SECTION: ClassVar[str] = "scene.mesh"
    min_component_m: float
    target_faces: int


@dataclass(frozen=True)
class HeightMapGrid:
    SECTION: ClassVar[str] = "scene.heightmap"
    cell_m: float
    max_above_floor_m: float


@dataclass(frozen=True)
class SceneMesh:
    SECTION: ClassVar[str] = ""
    mesh: MeshCleanup
    heightmap: HeightMapGrid


@dataclass(frozen=True)
class SceneMarkers:
    SECTION: ClassVar[str] = "scene.markers"
    min_views: int
    max_error_px: float


@dataclass(frozen=True)
class SceneEval:
    SECTION: ClassVar[str] = "scene.eval"
    samples: int
    depth: DepthTruncation


# --- views


@dataclass(frozen=True)
class ViewIngest:
    SECTION: ClassVar[str] = "spectacularai"
    min_tracked_ratio: float


@dataclass(frozen=True)
class ViewFrames:
    SECTION: ClassVar[str] = "views"
    scale: float
    jpeg_quality: int
    max_gap_frames: int


@dataclass(frozen=True)
class ViewTrajectory:
    SECTION: ClassVar[str] = "views"
    min_trajectory_coverage: float
    max_trajectory_gap_frames: int


@dataclass(frozen=True)
class SyncViews:
    SECTION: ClassVar[str] = "sync"
    window: int
    max_disagreement_frames: int
    max_estimate_gap_frames: float
    min_overlap: float
    truncate_px: float


@dataclass(frozen=True)
class RegisterViews:
    SECTION: ClassVar[str] = "register"
    samples: int
    max_features: int
    first_octave: Literal[-1, 0]
    ratio: float
    max_error_px: float
    min_inliers: int
    min_registered_ratio: float
    ransac_threshold_m: float
    with_scale: bool
    drift_knot_spacing_s: float
    drift_smoothness: float
    outlier_m: float
    outlier_deg: float


@dataclass(frozen=True)
class RefineCameras:
    SECTION: ClassVar[str] = "refine"
    drift_smoothness: float
    human_weight: float
    min_conf: float


# --- keypoints


@dataclass(frozen=True)
class SimulatedDetector:
    SECTION: ClassVar[str] = "keypoints.simulated"
    sigma_px: float
    dropout: float
    swap_frames: float
    seed: int


@dataclass(frozen=True)
class KeypointDetector:
    SECTION: ClassVar[str] = "keypoints"
    backend: Literal["mediapipe", "simulated", "import"]
    import_layout: Literal[
        "auto", "body_25", "body_25b", "coco_18", "coco_17", "halpe_26", "wholebody_23", "wholebody_133"
    ]
    import_person: Literal["auto"] | int
    simulated: SimulatedDetector
    body_model: BodyModel


# --- human


@dataclass(frozen=True)
class Triangulate:
    SECTION: ClassVar[str] = "triangulate"
    floor_conf: float
    gate_px: float
    sigma_px: float
    robust_px: float
    bone_sigma_m: float
    accel_sigma_mps2: float
    start_sigma_m: float
    max_gap_s: float
    iterations: int
    tolerance: float


@dataclass(frozen=True)
class FitWeights:
    SECTION: ClassVar[str] = "fit.weights"
    keypoints3d: float
    reprojection: float
    velocity: float
    acceleration: float
    pose_prior: float
    pose_l2: float
    shape: float
    feet_above_ground: float
    feet_still: float


@dataclass(frozen=True)
class FitBody:
    SECTION: ClassVar[str] = "fit"
    device: Literal["auto", "cpu", "cuda"]
    dtype: Literal["auto", "float32", "float64"]
    iterations_stage_a: int
    iterations_stage_b: int
    tolerance: float
    gmm_prior: str
    stance: Stance
    weights: FitWeights
    body_model: BodyModel


@dataclass(frozen=True)
class ContactProposal:
    SECTION: ClassVar[str] = "contact.propose"
    still_speed_mps: float
    near_m: float
    min_still_s: float
    window_s: float


@dataclass(frozen=True)
class AlignContact:
    SECTION: ClassVar[str] = "contact"
    method: Literal["closed_form", "gradient_descent"]
    gate_m: float
    tolerance_m: float
    scan_gate_px: float
    use_proposed: bool
    propose: ContactProposal
    body_model: BodyModel


# --- the monocular baseline


@dataclass(frozen=True)
class MonoChunks:
    SECTION: ClassVar[str] = "mono.chunk"
    size: int
    overlap: int


@dataclass(frozen=True)
class MonoScene:
    SECTION: ClassVar[str] = "mono.scene"
    backend: Literal["sfm", "import"]
    max_features: int
    cell_px: int
    chunk: MonoChunks
    stride: int = key("mono.stride")


@dataclass(frozen=True)
class MonoHuman:
    SECTION: ClassVar[str] = "mono.human"
    backend: Literal["fit", "import"]
    min_conf: float
    iterations: list[int]
    prior: float
    body_model: BodyModel


@dataclass(frozen=True)
class MonoScale:
    SECTION: ClassVar[str] = "mono.scale"
    points: Literal["body", "feet"]
    search_px: float


@dataclass(frozen=True)
class MonoWorld:
    SECTION: ClassVar[str] = "mono.world"
    threshold_m: float


@dataclass(frozen=True)
class MonoAlign:
    SECTION: ClassVar[str] = "mono.scene"
    threshold: float
    min_confidence: float
    min_inliers: float
    scale: MonoScale
    world: MonoWorld
    body_model: BodyModel


# --- simulator exports


@dataclass(frozen=True)
class Coacd:
    SECTION: ClassVar[str] = "export.colliders.coacd"
    thickness_m: float
    threshold: float
    resolution: int
    mcts_iterations: int
    mcts_nodes: int
    mcts_max_depth: int
    seed: int


@dataclass(frozen=True)
class Slabs:
    SECTION: ClassVar[str] = "export.colliders.slabs"
    flatness_m: float
    max_gap_m: float
    thickness_m: float
    min_part_m: float
    noise_m2: float


@dataclass(frozen=True)
class ExportScene:
    SECTION: ClassVar[str] = "export.colliders"
    method: Literal["coacd", "slabs"]
    target_faces: int
    tile_m: float
    coacd: Coacd
    slabs: Slabs

    def method_settings(self) -> dict:
        """The chosen decomposition's own settings."""
        return asdict(self.coacd if self.method == "coacd" else self.slabs)


@dataclass(frozen=True)
class Humanoid:
    SECTION: ClassVar[str] = "export.humanoid"
    kp: float
    kd: float


@dataclass(frozen=True)
class ExportSim:
    SECTION: ClassVar[str] = ""
    humanoid: Humanoid
    body_model: BodyModel


@dataclass(frozen=True)
class ReplaySim:
    SECTION: ClassVar[str] = "export.replay"
    contact_margin_m: float
    touch_m: float
    perturb_m: float
    perturb_rad: float
    seed: int


# --- quality control


@dataclass(frozen=True)
class Qc:
    SECTION: ClassVar[str] = "qc"
    max_registration_px: float
    max_reprojection_px: float
    max_foot_sliding_mm: float
    stance: Stance
    min_registered_ratio: float = key("register.min_registered_ratio")
    min_keypoint_conf: float = key("refine.min_conf")
    max_sync_disagreement_frames: int = key("sync.max_disagreement_frames")
    max_contact_residual_m: float = key("contact.gate_m")


@dataclass(frozen=True)
class OverlayVideo:
    SECTION: ClassVar[str] = "overlay"
    max_height: int
    step: int
    mesh_alpha: float
    crf: int
    preset: Literal["ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower", "veryslow"]
    body_model: BodyModel
