"""CPU rendering of the demo room (and a body) with Open3D ray casting."""

from __future__ import annotations

import multiprocessing
import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from ..geometry import invert, pixel_corner_intrinsics
from .room import TEXEL_M, Room, build_room

_LIGHTS = (
    np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0]),
    np.array([-0.6, 0.5, 0.3]) / np.linalg.norm([-0.6, 0.5, 0.3]),
)

Body = tuple[np.ndarray, np.ndarray, Callable[[np.ndarray, np.ndarray], np.ndarray]]
Job = tuple[np.ndarray, np.ndarray, int, int, Body | None]  # K, c2w, width, height, body: render's arguments


@dataclass
class Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres along the optical axis, 0 where nothing was hit
    person: np.ndarray  # (H, W) bool, pixels that see the body


def _tensor_mesh(vertices: np.ndarray, faces: np.ndarray) -> o3d.t.geometry.TriangleMesh:
    return o3d.t.geometry.TriangleMesh(
        o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.int32))
    )


class Renderer:
    def __init__(self, room: Room):
        self.room = room
        self.meshes = [_tensor_mesh(*obj.mesh()) for obj in room.objects]
        # Every object's three textures in one float32 atlas of texels (the colour buffer's type,
        # so a lookup gives the same value as the float64 texture cast on assignment); per object
        # and axis the atlas offset, width and height, to look a texel up by one flat index.
        textures = [tex for obj in room.objects for tex in obj.textures]
        self.atlas = np.concatenate([tex.reshape(-1, 3) for tex in textures]).astype(np.float32)
        sizes = np.array([tex.shape[0] * tex.shape[1] for tex in textures])
        self.offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).reshape(-1, 3)
        self.tex_width = np.array([tex.shape[1] for tex in textures]).reshape(-1, 3)
        self.tex_height = np.array([tex.shape[0] for tex in textures]).reshape(-1, 3)
        self.origin = np.array([obj.origin for obj in room.objects], float)

    def render(self, K: np.ndarray, c2w: np.ndarray, width: int, height: int, body: Body | None = None) -> Frame:
        """Render colour, depth and the person mask; ``body`` is (vertices, faces, look), where
        ``look(triangles, barycentric)`` colours the body's hit points (``capture4d.demo.look.Look``)."""
        rays, hit = self._cast(K, c2w, width, height, body)
        t_hit = hit["t_hit"].numpy().reshape(-1)
        geometry = hit["geometry_ids"].numpy().reshape(-1).astype(np.int64)
        normals = hit["primitive_normals"].numpy().reshape(-1, 3)
        valid = np.isfinite(t_hit)
        points = rays[:, :3] + rays[:, 3:] * np.where(valid, t_hit, 0)[:, None]
        colour = np.zeros((len(t_hit), 3), np.float32)
        room = valid & (geometry < len(self.meshes))
        colour[room] = self._texels(points, normals, np.where(room, geometry, 0))[room]
        person = valid & (geometry == len(self.meshes)) if body is not None else np.zeros(len(t_hit), bool)
        if body is not None:
            prim = hit["primitive_ids"].numpy().reshape(-1)[person].astype(np.int64)
            uv = hit["primitive_uvs"].numpy().reshape(-1, 2)[person]
            bary = np.stack([1 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1)
            colour[person] = body[2](prim, bary).astype(np.float32)
        colour *= _shade(normals, rays[:, 3:])[:, None].astype(np.float32)
        rgb = (np.clip(colour, 0, 1) * 255).astype(np.uint8).reshape(height, width, 3)
        w2c = invert(c2w)
        z = points @ w2c[2, :3] + w2c[2, 3]
        depth = np.where(valid, z, 0).astype(np.float32).reshape(height, width)
        return Frame(rgb, depth, person.reshape(height, width))

    def frames(self, jobs: Iterable[Job]) -> Iterator[Frame]:
        """The frame of each job, in order (:class:`RenderPool` renders them side by side)."""
        for job in jobs:
            yield self.render(*job)

    def _cast(self, K, c2w, width: int, height: int, body: Body | None):
        """The camera's rays (one per pixel, origin and direction) and what each hits: the room's
        objects are geometries 0, 1, ..., the body the last."""
        scene = o3d.t.geometry.RaycastingScene()
        for mesh in self.meshes:
            scene.add_triangles(mesh)
        if body is not None:
            scene.add_triangles(_tensor_mesh(body[0], body[1]))
        rays = scene.create_rays_pinhole(
            o3d.core.Tensor(pixel_corner_intrinsics(K)), o3d.core.Tensor(invert(c2w).astype(np.float64)), width, height
        )
        hit = scene.cast_rays(rays)
        return rays.numpy().reshape(-1, 6), hit

    def _texels(self, points: np.ndarray, normals: np.ndarray, objects: np.ndarray) -> np.ndarray:
        """Each room hit's texel: the texture of its object's face orientation (the normal's
        dominant axis), at the point's position in texels from the object's origin."""
        axis = np.argmax(np.abs(normals), axis=1)
        rel = (points - self.origin[objects]) / TEXEL_M
        # The texture's column runs along the first other axis, its row along the second.
        u = np.where(axis == 0, rel[:, 1], rel[:, 0]).astype(int)
        v = np.where(axis == 2, rel[:, 1], rel[:, 2]).astype(int)
        width = self.tex_width[objects, axis]
        col = np.clip(u, 0, width - 1)
        row = np.clip(v, 0, self.tex_height[objects, axis] - 1)
        return self.atlas[self.offset[objects, axis] + row * width + col]


def _shade(normals: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Lambertian shading with two lights; normals turned toward the camera."""
    facing = np.einsum("ij,ij->i", normals, directions) > 0
    normals = np.where(facing[:, None], -normals, normals)
    return 0.45 + 0.4 * np.clip(normals @ _LIGHTS[0], 0, 1) + 0.2 * np.clip(normals @ _LIGHTS[1], 0, 1)


_RENDERERS: dict[tuple, Renderer] = {}  # a pool worker's renderer, by its room's key


def _render(key: tuple, job: Job) -> Frame:
    if key not in _RENDERERS:
        _RENDERERS.clear()  # one room at a time
        _RENDERERS[key] = Renderer(build_room(*key))
    return _RENDERERS[key].render(*job)


class RenderPool:
    """Processes that render frames side by side, in order, a few frames ahead of the reader at
    most (so memory stays bounded however slowly the frames are written); none for one worker.

    The workers are forked when the pool is made, and OpenMP must run on one thread
    (``OMP_NUM_THREADS=1`` before Open3D loads, as ``scripts/demo_capture.py`` sets it): GNU
    OpenMP's thread pool does not survive a fork, and a worker forked after it started hangs
    at its first ray cast. A worker builds each room itself, from its key (``build_room``'s
    arguments).
    """

    def __init__(self, workers: int):
        self.workers = max(1, int(workers))
        if self.workers > 1 and os.environ.get("OMP_NUM_THREADS") != "1":
            raise ValueError(f"{self.workers} render workers need OMP_NUM_THREADS=1 (a forked worker would hang)")
        self.pool = multiprocessing.get_context("fork").Pool(self.workers) if self.workers > 1 else None

    def bind(self, renderer: Renderer) -> Renderer | PooledRenderer:
        """What renders ``renderer``'s frames: the pool's workers, or the renderer itself without them."""
        return renderer if self.pool is None else PooledRenderer(self, renderer.room.key)

    def frames(self, key: tuple, jobs: Iterable[Job]) -> Iterator[Frame]:
        assert self.pool is not None
        pending: deque = deque()
        for job in jobs:
            pending.append(self.pool.apply_async(_render, (key, job)))
            if len(pending) > 2 * self.workers:
                yield pending.popleft().get()
        while pending:
            yield pending.popleft().get()

    def __enter__(self) -> RenderPool:
        return self

    def __exit__(self, *exc) -> None:
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()


@dataclass
class PooledRenderer:
    """A room's frames rendered by a :class:`RenderPool`'s workers."""

    pool: RenderPool
    key: tuple

    def frames(self, jobs: Iterable[Job]) -> Iterator[Frame]:
        return self.pool.frames(self.key, jobs)
