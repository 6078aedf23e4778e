"""CPU rendering of the demo room (and a body) with Open3D ray casting."""

from __future__ import annotations

import multiprocessing
import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from ..geometry import invert, pixel_corner_intrinsics, world_to_camera
from .room import TEXEL_M, Room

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
        # so a lookup gives the same value as the float64 texture cast on assignment).
        textures = [tex for obj in room.objects for tex in obj.textures]
        self.atlas = np.concatenate([tex.reshape(-1, 3) for tex in textures], dtype=np.float32)
        self.triangles = _TriangleTexels(room, textures)
        self._room_scene: o3d.t.geometry.RaycastingScene | None = None  # for frames without the body

    def render(self, K: np.ndarray, c2w: np.ndarray, width: int, height: int, body: Body | None = None) -> Frame:
        """Render colour, depth and the person mask; ``body`` is (vertices, faces, look), where
        ``look(triangles, barycentric)`` colours the body's hit points (``capture4d.demo.look.Look``)."""
        rays, hit = self._cast(K, c2w, width, height, body)
        t_hit = hit["t_hit"].numpy().reshape(-1)
        geometry = hit["geometry_ids"].numpy().reshape(-1)
        normals = hit["primitive_normals"].numpy().reshape(-1, 3)
        valid = np.isfinite(t_hit)
        points = rays[:, :3] + rays[:, 3:] * np.where(valid, t_hit, 0)[:, None]
        # Every pixel as if it saw the room (the room's objects are the first geometries; the
        # body's and missed pixels are set after), looked up in one pass without masking.
        primitives = hit["primitive_ids"].numpy().reshape(-1)
        triangle = self.triangles.index(geometry, primitives)
        colour = self._texels(points, triangle)
        shade = self.triangles.shade(triangle, normals, rays)
        room = valid & (geometry < len(self.meshes))
        if not room.all():
            colour[~room] = 0
        person = np.zeros(len(t_hit), bool)
        if body is not None:
            seen = np.flatnonzero(valid & (geometry == len(self.meshes)))
            person[seen] = True
            uv = np.take(hit["primitive_uvs"].numpy().reshape(-1, 2), seen, axis=0)
            bary = np.stack([1 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1)
            colour[seen] = body[2](np.take(primitives, seen).astype(np.int64), bary).astype(np.float32)
            shade[seen] = _shade(np.take(normals, seen, axis=0), np.take(rays, seen, axis=0)[:, 3:])
        colour *= shade[:, None].astype(np.float32)
        rgb = (np.clip(colour, 0, 1) * 255).astype(np.uint8).reshape(height, width, 3)
        z = world_to_camera(points, c2w)[:, 2]
        depth = np.where(valid, z, 0).astype(np.float32).reshape(height, width)
        return Frame(rgb, depth, person.reshape(height, width))

    def frames(self, jobs: Iterable[Job]) -> Iterator[Frame]:
        """The frame of each job, in order (:class:`RenderPool` renders them side by side)."""
        for job in jobs:
            yield self.render(*job)

    def _cast(self, K, c2w, width: int, height: int, body: Body | None):
        """The camera's rays (one per pixel, origin and direction) and what each hits: the room's
        objects are geometries 0, 1, ..., the body the last. The body's frames cast into a scene
        of their own (the room and that frame's body), the others into the room's, built once."""
        if body is not None:
            scene = self._scene()
            scene.add_triangles(_tensor_mesh(body[0], body[1]))
        else:
            if self._room_scene is None:
                self._room_scene = self._scene()
            scene = self._room_scene
        rays = scene.create_rays_pinhole(
            o3d.core.Tensor(pixel_corner_intrinsics(K)), o3d.core.Tensor(invert(c2w).astype(np.float64)), width, height
        )
        hit = scene.cast_rays(rays, nthreads=1)  # one thread: the rule's threads are render processes
        return rays.numpy().reshape(-1, 6), hit

    def _scene(self) -> o3d.t.geometry.RaycastingScene:
        scene = o3d.t.geometry.RaycastingScene()
        for mesh in self.meshes:
            scene.add_triangles(mesh)
        return scene

    def _texels(self, points: np.ndarray, triangle: np.ndarray) -> np.ndarray:
        """Each room hit's texel: the texture of its triangle's face orientation (its normal's
        axis), at the point's position in texels from the object's origin."""
        t = self.triangles
        column, row = t.texel_position(points, triangle)
        width = np.take(t.width, triangle)
        np.clip(column, 0, width - 1, out=column)
        np.clip(row, 0, np.take(t.height, triangle) - 1, out=row)
        row *= width
        row += column
        row += np.take(t.offset, triangle)
        return np.take(self.atlas, row, axis=0)


class _TriangleTexels:
    """Per triangle of the room, where its texels lie and how it is lit: a hit's triangle is
    ``index(geometry, primitive)``; every lookup is a flat ``np.take`` (gathers by 2-D indices
    or boolean masks cost several times more, per pixel of every frame)."""

    def __init__(self, room: Room, textures: list[np.ndarray]):
        axes, objects = [], []
        for k, obj in enumerate(room.objects):
            vertices, faces = obj.mesh()
            corners = vertices[faces]
            normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
            axes.append(np.argmax(np.abs(normal), axis=1))
            objects.append(np.full(len(faces), k))
        self.first = np.concatenate([[0], np.cumsum([len(a) for a in axes])[:-1]])  # per object
        self.axis = np.concatenate(axes)
        obj = np.concatenate(objects)
        sizes = np.array([tex.shape[0] * tex.shape[1] for tex in textures])
        self.offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).reshape(-1, 3)[obj, self.axis]
        self.width = np.array([tex.shape[1] for tex in textures]).reshape(-1, 3)[obj, self.axis]
        self.height = np.array([tex.shape[0] for tex in textures]).reshape(-1, 3)[obj, self.axis]
        # The texture's column runs along the first other axis (y for an x face, else x), its
        # row along the second (y for a z face, else z); both from the object's origin.
        self.column_is_y, self.row_is_y = self.axis == 0, self.axis == 2
        origin = np.array([o.origin for o in room.objects], float)[obj]
        self.column_origin = np.where(self.column_is_y, origin[:, 1], origin[:, 0])
        self.row_origin = np.where(self.row_is_y, origin[:, 1], origin[:, 2])
        self.lights = np.array(_LIGHTS)  # (2, axis)

    def index(self, geometry: np.ndarray, primitive: np.ndarray) -> np.ndarray:
        """The triangle of each hit; any triangle for a hit off the room (the body, or none)."""
        last = len(self.axis) - 1
        return np.minimum(np.take(self.first, geometry, mode="clip") + primitive.astype(np.int64), last)

    def texel_position(self, points: np.ndarray, triangle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, y, z = points.T
        column = np.where(np.take(self.column_is_y, triangle), y, x) - np.take(self.column_origin, triangle)
        row = np.where(np.take(self.row_is_y, triangle), y, z) - np.take(self.row_origin, triangle)
        return (column / TEXEL_M).astype(np.int64), (row / TEXEL_M).astype(np.int64)

    def shade(self, triangle: np.ndarray, normals: np.ndarray, rays: np.ndarray) -> np.ndarray:
        """:func:`_shade` of room hits (``rays`` (N, 6): origins, directions), from each normal's
        one nonzero component: the room's faces are axis-aligned, so their normals' other
        components are exactly zero and each dot product is that component's product, the
        same number ``_shade`` computes (tests/test_demo.py checks it bit for bit)."""
        axis = np.take(self.axis, triangle)
        flat = 3 * np.arange(len(triangle)) + axis
        normal = np.take(normals.reshape(-1), flat)
        facing = normal * np.take(rays.reshape(-1), 2 * flat - axis + 3) > 0  # 6 i + 3 + axis
        normal = np.where(facing, -normal, normal).astype(np.float64)
        lit = [np.clip(normal * np.take(light, axis), 0, 1) for light in self.lights]
        return 0.45 + 0.4 * lit[0] + 0.2 * lit[1]


def _shade(normals: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Lambertian shading with two lights; normals turned toward the camera."""
    facing = np.einsum("ij,ij->i", normals, directions) > 0
    normals = np.where(facing[:, None], -normals, normals)
    return 0.45 + 0.4 * np.clip(normals @ _LIGHTS[0], 0, 1) + 0.2 * np.clip(normals @ _LIGHTS[1], 0, 1)


_RENDERER: list[Renderer] = []  # a pool worker's renderer, inherited from the process that forked it


def _adopt(renderer: Renderer) -> None:
    _RENDERER[:] = [renderer]


def _render(job: Job) -> Frame:
    return _RENDERER[0].render(*job)


class RenderPool:
    """A room's frames, rendered by processes side by side, in order, a few frames ahead of
    the reader at most (so memory stays bounded however slowly the frames are written); by
    the renderer itself for one worker.

    The workers are forked once the room's renderer is made, so each has its textures
    without building or copying them (the pages are shared), and OpenMP must run on one
    thread (``OMP_NUM_THREADS=1`` before Open3D loads, as ``scripts/demo_capture.py`` sets
    it): GNU OpenMP's thread pool does not survive a fork, and a worker forked after it
    started hangs at its first ray cast. With workers, this process casts no ray itself.
    """

    def __init__(self, renderer: Renderer, workers: int):
        self.renderer, self.workers = renderer, max(1, int(workers))
        if self.workers > 1 and os.environ.get("OMP_NUM_THREADS") != "1":
            raise ValueError(f"{self.workers} render workers need OMP_NUM_THREADS=1 (a forked worker would hang)")
        self.pool = None
        if self.workers > 1:  # forked: the workers get ``renderer`` by inheritance, not pickled
            self.pool = multiprocessing.get_context("fork").Pool(self.workers, _adopt, (renderer,))

    def frames(self, jobs: Iterable[Job]) -> Iterator[Frame]:
        if self.pool is None:
            yield from self.renderer.frames(jobs)
            return
        pending: deque = deque()
        for job in jobs:
            pending.append(self.pool.apply_async(_render, (job,)))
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
