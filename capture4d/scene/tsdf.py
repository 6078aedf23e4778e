"""TSDF fusion of the scan's depth frames with Open3D."""

from __future__ import annotations


import cv2
import numpy as np
import open3d as o3d

from ..geometry import invert
from ..io import read_depth, read_image
from ..logs import Progress
from .frames import Scan


def fuse(scan: Scan, scene: str, voxel_m: float, sdf_trunc_m: float, depth_trunc_m: float) -> o3d.geometry.TriangleMesh:
    """Integrate every frame with depth into a scalable TSDF volume and extract its mesh."""
    volume = o3d.pipelines.integration.ScalableTSDFVolume(
        voxel_length=voxel_m, sdf_trunc=sdf_trunc_m, color_type=o3d.pipelines.integration.TSDFVolumeColorType.RGB8
    )
    used = 0
    progress = Progress(f"scene {scene}: TSDF fusion", len(scan.frames), unit="frames")
    for step, frame in enumerate(scan.frames, 1):
        progress(step, fused=used)
        if frame.depth is None:
            continue
        depth = read_depth(scan.root / frame.depth, scan.depth_scale, scene)
        rgb = read_image(scan.root / frame.image, scene)
        K = frame.K.copy()
        h, w = depth.shape
        if (w, h) != (frame.width, frame.height):  # depth at its own resolution: bring colour and K to it
            K[0] *= w / frame.width
            K[1] *= h / frame.height
            rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            o3d.geometry.Image(np.ascontiguousarray(rgb)),
            o3d.geometry.Image(depth),
            depth_scale=1.0,
            depth_trunc=depth_trunc_m,
            convert_rgb_to_intensity=False,
        )
        intrinsic = o3d.camera.PinholeCameraIntrinsic(w, h, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        volume.integrate(rgbd, intrinsic, invert(frame.c2w))
        used += 1
    if used == 0:
        raise ValueError(f"scene {scene!r}: the scan has no depth frames to fuse")
    mesh = volume.extract_triangle_mesh()
    if len(mesh.triangles) == 0:
        raise ValueError(
            f"scene {scene!r}: TSDF fusion produced an empty mesh "
            f"(voxel {voxel_m} m, depth truncation {depth_trunc_m} m)"
        )
    mesh.compute_vertex_normals()
    return mesh
