"""The viewer: camera conventions, clear errors, and a headless browser that draws the scene."""

import base64
import contextlib
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import time
import urllib.request

import numpy as np
import open3d as o3d
import pytest
import torch
import viser.transforms as vtf
from PIL import Image
from websockets.sync.client import connect

from capture4d.body.lbs import BodyModel
from capture4d.body.model_file import STANDIN, load_body_model
from capture4d.contracts import Body, Cameras
from capture4d.geometry import look_at
from capture4d.io import InputError, write_json
from capture4d.sheet import write_markers
from capture4d.viewer import BODY_COLOR, CAMERA_COLORS, SCENE_COLOR, camera_pose, serve

CHROMIUM = shutil.which("chromium")
# Headless as root without a GPU: WebGL through SwiftShader; no background networking
# (chromium stalls on refused connections), and any host but this one fails at once.
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
    "--remote-debugging-port=0",
]
FRAMES = 10


def write_sequence(root):
    """A floor with a box, a body walking across it, two phones filming it, two markers."""
    scene_dir = root / "room" / "scene"
    scene_dir.mkdir(parents=True)
    floor = o3d.geometry.TriangleMesh.create_box(4.0, 4.0, 0.02).translate((-2.0, -2.0, -0.02))
    box = o3d.geometry.TriangleMesh.create_box(0.6, 0.6, 0.5).translate((1.0, 0.6, 0.0))
    o3d.io.write_triangle_mesh(str(scene_dir / "mesh.ply"), floor + box)
    write_markers(
        scene_dir / "markers.tsv",
        [{"scene": "room", "id": i, "x": x, "y": -1.0, "z": 0.0} for i, x in enumerate((-1.0, 1.0))],
    )

    sequence_dir = root / "room" / "take"
    standing = np.array([np.pi / 2, 0.0, 0.0])  # the canonical Y-up body stood up in the Z-up world
    smpl = {
        "global_orient": np.tile(standing, (FRAMES, 1)),
        "body_pose": np.zeros((FRAMES, 23, 3)),
        "betas": np.zeros(10),
        "transl": np.stack([np.linspace(-0.5, 0.5, FRAMES), np.zeros(FRAMES), np.full(FRAMES, 1.2)], 1),
    }
    model = BodyModel(load_body_model(STANDIN), dtype=torch.float64)
    posed = model.pose(smpl)
    keypoints = model.keypoints(torch.as_tensor(posed["vertices"]), torch.as_tensor(posed["joints"])).numpy()
    feet = model.feet(torch.as_tensor(posed["vertices"])).numpy()
    body = Body(**smpl, joints=posed["joints"], keypoints=keypoints, feet=feet, frame_ids=np.arange(FRAMES))
    body.save(sequence_dir / "body_aligned.npz")
    write_json(sequence_dir / "sync.json", {"frames": FRAMES, "fps": 30.0})
    K = np.array([[500.0, 0.0, 180.0], [0.0, 500.0, 320.0], [0.0, 0.0, 1.0]])
    for view, eye in (("v1", (-2.5, -2.5, 1.5)), ("v2", (2.5, -2.5, 1.5))):
        c2w = np.stack([look_at(np.array(eye), np.array([0.0, 0.0, 0.9]))] * FRAMES)
        frames = np.arange(FRAMES)
        cameras = Cameras(frames, frames, c2w, K, np.int64(360), np.int64(640), registered_frames=frames)
        cameras.save(sequence_dir / view / "cameras_aligned.npz")
    return sequence_dir


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class Page:
    """A browser tab driven over chromium's DevTools protocol."""

    def __init__(self, websocket):
        self.websocket, self.calls = websocket, 0

    def call(self, method, **params):
        self.calls += 1
        self.websocket.send(json.dumps({"id": self.calls, "method": method, "params": params}))
        while (reply := json.loads(self.websocket.recv(timeout=30))).get("id") != self.calls:
            pass  # an event
        assert "error" not in reply, f"{method}: {reply['error']}"
        return reply["result"]

    def screenshot(self) -> np.ndarray:
        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)


@contextlib.contextmanager
def headless_page(profile, width=1280, height=800):
    """A tab of a headless chromium; the browser and its helpers are ended whatever happens."""
    assert CHROMIUM, "chromium is not installed: apt-get install chromium (./run pytest --all does)"
    browser = subprocess.Popen(
        [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "about:blank"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        port_file = profile / "DevToolsActivePort"  # the debugging port chromium chose, once it listens
        for _ in range(200):
            if port_file.exists() and "\n" in port_file.read_text():
                break
            time.sleep(0.1)
        port = port_file.read_text().split()[0]
        tabs = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10))
        with connect(next(t for t in tabs if t["type"] == "page")["webSocketDebuggerUrl"], max_size=None) as ws:
            page = Page(ws)
            page.call(
                "Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False
            )
            yield page
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(browser.pid, signal.SIGKILL)
        browser.wait()


def mask_of(image, color) -> np.ndarray:
    """Where ``color`` is drawn, lit brighter or darker: its chroma (colour less its grey), and not white."""
    chroma = image - image.mean(-1, keepdims=True)
    target = np.subtract(color, np.mean(color))
    return (np.linalg.norm(chroma - target, axis=-1) < 30) & (image.min(-1) < 235)


EXPECTED = {
    "scene": (SCENE_COLOR, 20000),
    "body": (BODY_COLOR, 400),
    **{f"camera {view}": (color, 300) for view, color in CAMERA_COLORS.items()},
}  # colour, least pixels


def wait_until_drawn(page, done=lambda masks: True, timeout_s=30):
    """Screenshots until every part of EXPECTED is drawn and ``done(masks)``; then the masks."""
    deadline = time.monotonic() + timeout_s
    while True:
        time.sleep(1)  # software WebGL takes seconds
        image = page.screenshot()
        image[:200, :320] = image[:130, 940:] = 255  # blank the notices (top left) and the controls (top right)
        masks = {name: mask_of(image, color) for name, (color, _) in EXPECTED.items()}
        counts = {name: int(mask.sum()) for name, mask in masks.items()}
        drawn = all(counts[name] > least for name, (_, least) in EXPECTED.items())
        if drawn and done(masks):
            return masks
        assert time.monotonic() < deadline, f"pixels drawn: {counts}" + (", but not done" if drawn else "")


def test_camera_pose_keeps_opencv_axes():
    c2w = look_at(np.array([1.0, -2.0, 1.5]), np.array([0.0, 0.0, 1.0]))
    wxyz, position = camera_pose(np.stack([c2w, c2w]))
    np.testing.assert_allclose(vtf.SO3(wxyz[1]).as_matrix(), c2w[:3, :3], atol=1e-9)
    np.testing.assert_allclose(position[0], [1.0, -2.0, 1.5])


def test_missing_input_is_named(tmp_path):
    sequence_dir = write_sequence(tmp_path)
    with pytest.raises(InputError, match="nowhere"):
        serve(tmp_path / "nowhere")
    (sequence_dir / "v2" / "cameras_aligned.npz").unlink()
    with pytest.raises(InputError, match="v2/cameras_aligned.npz"):
        serve(sequence_dir)


@pytest.mark.browser
def test_browser_draws_the_sequence_and_follows_the_slider(tmp_path):
    viewer = serve(write_sequence(tmp_path), port=free_port(), frame=FRAMES // 2)
    try:
        with headless_page(tmp_path / "profile") as page:
            page.call("Page.navigate", url=viewer.url)
            middle = np.nonzero(wait_until_drawn(page)["body"])[1].mean()
            viewer.slider.value = 0  # the body walks along +x, which the initial view shows to the right
            wait_until_drawn(page, lambda masks: np.nonzero(masks["body"])[1].mean() < middle - 20)
    finally:
        viewer.close()
