"""CPU rendering of the demo room (and a body) with Open3D ray casting."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from ..geometry import invert, pixel_corner_intrinsics
from .room import TEXEL_M, Room

_LIGHTS = (
    np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0]),
    np.array([-0.6, 0.5, 0.3]) / np.linalg.norm([-0.6, 0.5, 0.3]),
)


@dataclass
class Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres along the optical axis, 0 where nothing was hit
    person: np.ndarray  # (H, W) bool, pixels that see the body


class Renderer:
    def __init__(self, room: Room):
        self.room = room
        self.meshes = []
        for obj in room.objects:
            v, f = obj.mesh()
            self.meshes.append(
                o3d.t.geometry.TriangleMesh(o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(f.astype(np.int32)))
            )

    def render(
        self,
        K: np.ndarray,
        c2w: np.ndarray,
        width: int,
        height: int,
        body: tuple[np.ndarray, np.ndarray, Callable[[np.ndarray, np.ndarray], np.ndarray]] | None = None,
    ) -> Frame:
        """Render colour, depth and the person mask; ``body`` is (vertices, faces, look), where
        ``look(triangles, barycentric)`` colours the body's hit points (``capture4d.demo.look.Look``)."""
        scene = o3d.t.geometry.RaycastingScene()
        for mesh in self.meshes:
            scene.add_triangles(mesh)
        body_id = None
        if body is not None:
            verts, faces, _ = body
            body_id = scene.add_triangles(
                o3d.t.geometry.TriangleMesh(
                    o3d.core.Tensor(verts.astype(np.float32)), o3d.core.Tensor(faces.astype(np.int32))
                )
            )
        rays = scene.create_rays_pinhole(
            o3d.core.Tensor(pixel_corner_intrinsics(K)), o3d.core.Tensor(invert(c2w).astype(np.float64)), width, height
        )
        hit = scene.cast_rays(rays)
        rays = rays.numpy().reshape(-1, 6)
        t_hit = hit["t_hit"].numpy().reshape(-1)
        geometry = hit["geometry_ids"].numpy().reshape(-1).astype(np.int64)
        normals = hit["primitive_normals"].numpy().reshape(-1, 3)
        valid = np.isfinite(t_hit)
        points = rays[:, :3] + rays[:, 3:] * np.where(valid, t_hit, 0)[:, None]
        colour = np.zeros((len(t_hit), 3), np.float32)
        for gid, obj in enumerate(self.room.objects):
            sel = valid & (geometry == gid)
            if not sel.any():
                continue
            axis = np.argmax(np.abs(normals[sel]), axis=1)
            rel = (points[sel] - obj.origin) / TEXEL_M
            out = np.zeros((sel.sum(), 3), np.float32)
            for a in range(3):
                pick = axis == a
                if not pick.any():
                    continue
                u, v = [k for k in range(3) if k != a]
                tex = obj.textures[a]
                col = np.clip(rel[pick, u].astype(int), 0, tex.shape[1] - 1)
                row = np.clip(rel[pick, v].astype(int), 0, tex.shape[0] - 1)
                out[pick] = tex[row, col]
            colour[sel] = out
        person = np.zeros(len(t_hit), bool)
        if body is not None:
            person = valid & (geometry == body_id)
            prim = hit["primitive_ids"].numpy().reshape(-1)[person].astype(np.int64)
            uv = hit["primitive_uvs"].numpy().reshape(-1, 2)[person]
            bary = np.stack([1 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1)
            colour[person] = body[2](prim, bary).astype(np.float32)
        # Lambertian shading with two lights; normals turned toward the camera.
        facing = np.einsum("ij,ij->i", normals, rays[:, 3:]) > 0
        normals = np.where(facing[:, None], -normals, normals)
        shade = 0.45 + 0.4 * np.clip(normals @ _LIGHTS[0], 0, 1) + 0.2 * np.clip(normals @ _LIGHTS[1], 0, 1)
        colour *= shade[:, None].astype(np.float32)
        rgb = (np.clip(colour, 0, 1) * 255).astype(np.uint8).reshape(height, width, 3)
        w2c = invert(c2w)
        z = points @ w2c[2, :3] + w2c[2, 3]
        depth = np.where(valid, z, 0).astype(np.float32).reshape(height, width)
        return Frame(rgb, depth, person.reshape(height, width))
