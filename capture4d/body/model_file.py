"""Reading body-model files: the built-in stand-in, SMPL ``.npz`` and SMPL ``.pkl``.

The official SMPL pickles hold chumpy objects and old scipy classes, and were written
by Python 2. They are read with an unpickler that admits only the classes such a file
needs; chumpy arrays are turned into numpy arrays without importing chumpy. Anything
else (a pickle that would call ``os.system``, say) is refused before it runs.
"""

from __future__ import annotations

import codecs
import copyreg
import io
import pickle
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from ..io import InputError, read_npz
from .skeleton import NUM_BETAS, NUM_JOINTS, SMPL_COCO_FACE_VERTICES, SMPL_FOOT_KEYPOINT_VERTICES, SMPL_PARENTS

STANDIN = "standin"
REQUIRED = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "f")


@dataclass(frozen=True)
class BodyModelData:
    """The arrays of an SMPL-layout model, as float64/int numpy arrays."""

    v_template: np.ndarray  # (V, 3)
    shapedirs: np.ndarray  # (V, 3, 10)
    posedirs: np.ndarray  # (V, 3, 207)
    J_regressor: np.ndarray  # (24, V)
    weights: np.ndarray  # (V, 24)
    faces: np.ndarray  # (F, 3)
    parents: tuple[int, ...]
    coco_face_vertices: np.ndarray  # (5,) nose, left eye, right eye, left ear, right ear
    foot_keypoint_vertices: np.ndarray  # (6,) big toe, small toe, heel: left, then right
    name: str


class _ChumpyArray:
    """What a chumpy ``Ch`` becomes: its pickled state, of which ``x`` is the value."""

    def __setstate__(self, state):
        self.state = state

    def value(self) -> np.ndarray:
        if not isinstance(self.state, dict) or "x" not in self.state:
            raise InputError("a chumpy object in the model file has no plain array value ('x')")
        return np.asarray(self.state["x"])


def _scipy_sparse(name: str):
    import scipy.sparse

    return getattr(scipy.sparse, name)


def _numpy_core(name: str):
    from numpy._core import multiarray

    return getattr(multiarray, name)


# (module, name) -> the object it may resolve to. Python 2 pickles name numpy.core and
# copy_reg; numpy 2 keeps those functions in numpy._core.
_ALLOWED: dict[tuple[str, str], Callable[[], object]] = {
    ("numpy", "ndarray"): lambda: np.ndarray,
    ("numpy", "dtype"): lambda: np.dtype,
    ("copy_reg", "_reconstructor"): lambda: copyreg._reconstructor,  # type: ignore[attr-defined]
    ("copyreg", "_reconstructor"): lambda: copyreg._reconstructor,  # type: ignore[attr-defined]
    ("__builtin__", "object"): lambda: object,
    ("builtins", "object"): lambda: object,
    ("_codecs", "encode"): lambda: codecs.encode,  # how protocol-2 pickles written by Python 3 hold bytes
}
for _module in ("numpy.core.multiarray", "numpy._core.multiarray"):
    for _name in ("_reconstruct", "scalar"):
        _ALLOWED[(_module, _name)] = partial(_numpy_core, _name)
for _module in ("scipy.sparse.csc", "scipy.sparse._csc", "scipy.sparse.csr", "scipy.sparse._csr"):
    for _name in ("csc_matrix", "csr_matrix"):
        _ALLOWED[(_module, _name)] = partial(_scipy_sparse, _name)


class _ModelUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):
        if module.startswith("chumpy"):
            return _ChumpyArray
        if (module, name) in _ALLOWED:
            return _ALLOWED[(module, name)]()
        raise pickle.UnpicklingError(
            f"refused to load {module}.{name}: a body-model file holds "
            "only arrays, so this pickle is not one (or is unsafe)"
        )


def _as_array(value) -> np.ndarray:
    if isinstance(value, _ChumpyArray):
        return value.value()
    if hasattr(value, "toarray"):  # scipy sparse
        return value.toarray()
    return np.asarray(value)


def read_pickle_model(path: Path) -> dict[str, np.ndarray]:
    try:
        data = _ModelUnpickler(io.BytesIO(path.read_bytes()), encoding="latin1").load()
    except (pickle.UnpicklingError, EOFError, AttributeError, ValueError, TypeError, KeyError, IndexError) as err:
        raise InputError(f"{path}: not a body-model file: {err}") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: not a body-model file: the pickle holds a {type(data).__name__}, not a dict")
    return {key: _as_array(value) for key, value in data.items() if not isinstance(value, str)}


def load_body_model(path: str | Path) -> BodyModelData:
    """Load ``standin`` (built in), or an SMPL ``.npz``/``.pkl`` file a user supplies."""
    if str(path) == STANDIN:
        from .standin import build_standin

        arrays, name = build_standin(), STANDIN
    else:
        path = Path(path)
        if not path.is_file():
            raise InputError(
                f"{path}: body-model file not found (SMPL cannot be shipped: "
                "download SMPL_NEUTRAL.pkl from the SMPL site and set body_model.path)"
            )
        if path.suffix == ".npz":
            arrays = read_npz(path)
        elif path.suffix == ".pkl":
            arrays = read_pickle_model(path)
        else:
            raise InputError(f"{path}: body model must be a .pkl or .npz file")
        name = path.name
    return _validate(arrays, name)


def _validate(arrays: dict[str, np.ndarray], name: str) -> BodyModelData:
    missing = [key for key in REQUIRED if key not in arrays]
    if missing:
        raise InputError(f"{name}: not a body-model file: missing arrays {missing}")
    v = np.asarray(arrays["v_template"], dtype=np.float64)
    n = len(v)
    shapedirs = np.asarray(arrays["shapedirs"], dtype=np.float64)[:, :, :NUM_BETAS]
    checks = {
        "v_template": (v.shape, (n, 3)),
        "shapedirs": (shapedirs.shape, (n, 3, NUM_BETAS)),
        "posedirs": (np.shape(arrays["posedirs"]), (n, 3, 9 * (NUM_JOINTS - 1))),
        "J_regressor": (np.shape(arrays["J_regressor"]), (NUM_JOINTS, n)),
        "weights": (np.shape(arrays["weights"]), (n, NUM_JOINTS)),
    }
    for key, (got, want) in checks.items():
        if tuple(got) != want:
            raise InputError(f"{name}: array {key!r} has shape {tuple(got)}, expected {want}")
    if "kintree_table" in arrays:
        parents = tuple(int(p) if p < NUM_JOINTS else -1 for p in np.asarray(arrays["kintree_table"])[0])
        if parents != SMPL_PARENTS:
            raise InputError(f"{name}: kinematic tree differs from SMPL's")
    face = arrays.get("coco_face_vertices", np.array(SMPL_COCO_FACE_VERTICES))
    feet = arrays.get("foot_keypoint_vertices", np.array(SMPL_FOOT_KEYPOINT_VERTICES))
    if max(face.max(), feet.max()) >= n:
        raise InputError(
            f"{name}: model has {n} vertices; keypoint vertex map needs "
            f"{max(face.max(), feet.max()) + 1} (give coco_face_vertices and foot_keypoint_vertices)"
        )
    return BodyModelData(
        v_template=v,
        shapedirs=shapedirs,
        posedirs=np.asarray(arrays["posedirs"], dtype=np.float64),
        J_regressor=np.asarray(arrays["J_regressor"], dtype=np.float64),
        weights=np.asarray(arrays["weights"], dtype=np.float64),
        faces=np.asarray(arrays["f"], dtype=np.int64),
        parents=SMPL_PARENTS,
        coco_face_vertices=np.asarray(face, dtype=np.int64),
        foot_keypoint_vertices=np.asarray(feet, dtype=np.int64),
        name=name,
    )
