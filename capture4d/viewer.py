"""A browser viewer of a processed sequence (viser): the scene mesh, the body over time,
both phones' camera frustums and the contact markers, in the Z-up world.

    python -m capture4d.viewer results/demo/seq0     # then open the printed URL
"""

from __future__ import annotations

import argparse
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import open3d as o3d
import torch
import viser
import viser.transforms as vtf

from .body.lbs import BodyModel
from .body.model_file import load_body_model
from .contracts import Body, Cameras
from .io import InputError, read_json
from .scene.ply import read_mesh
from .sheet import read_markers
from .views import VIEWS

SCENE_COLOR = (200, 200, 195)
BODY_COLOR = (235, 120, 40)
CAMERA_COLORS = {"v1": (220, 40, 40), "v2": (40, 90, 220)}
MARKER_COLOR = (30, 170, 60)


@dataclass
class Camera:
    """One phone's camera per frame, in viser's terms."""

    wxyz: np.ndarray  # (T, 4) orientation quaternion
    position: np.ndarray  # (T, 3)
    fov: float  # vertical field of view, radians
    aspect: float  # width over height


@dataclass
class Sequence:
    fps: float
    body_vertices: np.ndarray  # (T, V, 3) float32
    body_faces: np.ndarray  # (F, 3)
    cameras: dict[str, Camera]


@dataclass
class Scene:
    vertices: np.ndarray
    faces: np.ndarray
    markers: list[dict]


def _require(path: Path, what: str = "file") -> Path:
    if not path.exists():
        raise InputError(f"{path}: {what} not found")
    return path


def camera_pose(c2w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """viser's (wxyz, position) of camera-to-world matrices (..., 4, 4).

    viser's frustums use OpenCV's camera axes too (x right, y down, z forward), so the
    orientation is c2w's rotation itself.
    """
    return vtf.SO3.from_matrix(c2w[..., :3, :3]).wxyz, c2w[..., :3, 3]


def load_camera(path: Path, frames: int) -> Camera:
    data = Cameras.load(_require(path)).as_dict()
    if len(data["c2w"]) != frames:
        raise InputError(f"{path}, field 'c2w': {len(data['c2w'])} frames, but the body has {frames}")
    wxyz, position = camera_pose(data["c2w"])
    height = float(data["height"])
    fov = 2.0 * np.arctan(height / (2.0 * data["K"][1, 1]))
    return Camera(wxyz, position, float(fov), float(data["width"]) / height)


def load_sequence(sequence_dir: Path, body_model: str = "standin") -> Sequence:
    """The aligned body's vertices per frame, both cameras and the frame rate."""
    body = Body.load(_require(sequence_dir / "body_aligned.npz")).smpl()
    fps = read_json(_require(sequence_dir / "sync.json")).get("fps")
    if not fps or fps <= 0:
        raise InputError(f"{sequence_dir / 'sync.json'}, field 'fps': missing or not positive")
    model = BodyModel(load_body_model(body_model))
    with torch.no_grad():
        vertices = model(*(torch.as_tensor(body[key], dtype=torch.float32) for key in Body.SMPL))["vertices"]
    frames = len(vertices)
    cameras = {view: load_camera(sequence_dir / view / "cameras_aligned.npz", frames) for view in VIEWS}
    return Sequence(float(fps), vertices.numpy(), model.faces.numpy(), cameras)


def load_scene(scene_dir: Path, max_faces: int = 50_000) -> Scene:
    """The scene mesh, decimated to at most ``max_faces`` for the browser, and the markers."""
    vertices, faces = read_mesh(_require(scene_dir / "mesh.ply"))
    if len(faces) > max_faces:
        mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(faces))
        mesh = mesh.simplify_quadric_decimation(max_faces)
        vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    return Scene(vertices, faces, read_markers(_require(scene_dir / "markers.tsv")))


class Viewer:
    """A running viewer: ``url`` to open, ``close()`` to stop it."""

    def __init__(self, sequence: Sequence, scene: Scene, port: int, host: str, frame: int = 0):
        self.sequence = sequence
        self.server = server = viser.ViserServer(host=host, port=port, verbose=False)
        self.url = f"http://{'localhost' if host == '0.0.0.0' else host}:{server.get_port()}"
        server.scene.set_up_direction("+z")
        shown = np.concatenate([scene.vertices, *(camera.position for camera in sequence.cameras.values())])
        low, high = shown.min(0), shown.max(0)
        size = float(np.max(high - low))
        server.initial_camera.look_at = (low + high) / 2
        server.initial_camera.position = (low + high) / 2 + np.array([-0.2, -0.7, 0.8]) * size

        server.scene.add_mesh_simple("/scene", scene.vertices, scene.faces, color=SCENE_COLOR)
        for marker in scene.markers:
            position = (marker["x"], marker["y"], marker["z"])
            server.scene.add_icosphere(f"/markers/{marker['id']}", radius=0.04, color=MARKER_COLOR, position=position)
            server.scene.add_label(f"/markers/{marker['id']}/label", f"marker {marker['id']}")
        frames = len(sequence.body_vertices)
        frame = min(max(frame, 0), frames - 1)
        self.body = server.scene.add_mesh_simple(
            "/body", sequence.body_vertices[frame], sequence.body_faces, color=BODY_COLOR
        )
        self.frustums = {
            view: server.scene.add_camera_frustum(
                f"/cameras/{view}",
                fov=camera.fov,
                aspect=camera.aspect,
                scale=0.25,
                color=CAMERA_COLORS[view],
                wxyz=camera.wxyz[frame],
                position=camera.position[frame],
            )
            for view, camera in sequence.cameras.items()
        }

        self.slider = server.gui.add_slider("frame", min=0, max=frames - 1, step=1, initial_value=frame)
        self.playing = server.gui.add_checkbox("play", initial_value=False)
        self.slider.on_update(lambda _: self.show(int(self.slider.value)))
        self._stop = threading.Event()
        self._player = threading.Thread(target=self._play, daemon=True)
        self._player.start()

    def show(self, frame: int) -> None:
        """Move the body and the cameras to ``frame``."""
        with self.server.atomic():
            self.body.vertices = self.sequence.body_vertices[frame]
            for view, frustum in self.frustums.items():
                camera = self.sequence.cameras[view]
                frustum.wxyz = camera.wxyz[frame]
                frustum.position = camera.position[frame]

    def _play(self) -> None:
        """Advance the slider at the sequence's frame rate while 'play' is ticked."""
        while not self._stop.wait(1.0 / self.sequence.fps):
            if self.playing.value:
                self.slider.value = (int(self.slider.value) + 1) % len(self.sequence.body_vertices)  # type: ignore[misc]

    def close(self) -> None:
        self._stop.set()
        self._player.join()
        self.server.stop()


def serve(
    sequence_dir: str | Path,
    scene_dir: str | Path | None = None,
    body_model: str = "standin",
    port: int = 8080,
    host: str = "127.0.0.1",
    frame: int = 0,
    max_scene_faces: int = 50_000,
) -> Viewer:
    """Start the viewer of a sequence folder (``results/<scene>/<sequence>``) in the background;
    the scene's folder is ``results/<scene>/scene`` unless given."""
    sequence_dir = _require(Path(sequence_dir), "sequence folder")
    scene_dir = Path(scene_dir) if scene_dir is not None else sequence_dir.parent / "scene"
    return Viewer(load_sequence(sequence_dir, body_model), load_scene(scene_dir, max_scene_faces), port, host, frame)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m capture4d.viewer", description=__doc__.split("\n\n")[0])
    parser.add_argument("sequence_dir", type=Path, help="a sequence's results, e.g. results/demo/seq0")
    parser.add_argument("--scene-dir", type=Path, help="the scene's results (default: <results>/<scene>/scene)")
    parser.add_argument("--body-model", default="standin", help="'standin' or an SMPL .pkl/.npz (default: standin)")
    parser.add_argument("--port", type=int, default=8080)
    parser.add_argument("--host", default="127.0.0.1", help="0.0.0.0 to serve other machines")
    parser.add_argument("--frame", type=int, default=0, help="the frame shown first")
    parser.add_argument("--max-scene-faces", type=int, default=50_000, help="decimate the scene mesh to this")
    args = parser.parse_args(argv)
    try:
        viewer = serve(
            args.sequence_dir, args.scene_dir, args.body_model, args.port, args.host, args.frame, args.max_scene_faces
        )
    except InputError as err:
        parser.exit(1, f"error: {err}\n")
    print(f"capture4d viewer: open {viewer.url} (Ctrl-C stops it)", flush=True)
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()


if __name__ == "__main__":
    main()
