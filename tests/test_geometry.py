import numpy as np

from capture4d.geometry import invert, look_at, project, rigid, rot_z, rotation_angle_deg, umeyama


def test_look_at_uses_opencv_axes():
    c2w = look_at(np.array([0.0, 0.0, 1.5]), np.array([3.0, 0.0, 1.5]))
    right, down, forward = c2w[:3, 0], c2w[:3, 1], c2w[:3, 2]
    np.testing.assert_allclose(forward, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(down, [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(right, [0, -1, 0], atol=1e-12)


def test_project_and_invert():
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    c2w = look_at(np.array([1.0, 2.0, 1.0]), np.array([1.0, 5.0, 1.0]))
    pix, depth = project(np.array([[1.0, 5.0, 1.0], [1.5, 5.0, 0.5]]), K, c2w)
    np.testing.assert_allclose(pix[0], [320, 240])
    np.testing.assert_allclose(depth, [3, 3])
    assert pix[1, 0] > 320 and pix[1, 1] > 240  # right and below
    np.testing.assert_allclose(invert(c2w) @ c2w, np.eye(4), atol=1e-12)


def test_umeyama_recovers_similarity():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(50, 3))
    rot = rigid(rot_z(0.7), np.zeros(3))[:3, :3] @ np.array(
        [[1, 0, 0], [0, np.cos(0.3), -np.sin(0.3)], [0, np.sin(0.3), np.cos(0.3)]]
    )
    dst = 1.7 * src @ rot.T + np.array([1.0, -2.0, 0.5])
    s, r, t = umeyama(src, dst)
    assert abs(s - 1.7) < 1e-10
    assert rotation_angle_deg(r, rot) < 1e-6
    np.testing.assert_allclose(t, [1.0, -2.0, 0.5], atol=1e-10)


def test_open3d_rays_with_pixel_corner_intrinsics_meet_projected_pixels():
    """Open3D's ray casting (like COLMAP) puts the first pixel's centre at (0.5, 0.5): with the
    shifted K, the ray through pixel (u, v) hits the point this project's K projects to (u, v)."""
    import open3d as o3d

    from capture4d.geometry import pixel_corner_intrinsics

    K = np.array([[300.0, 0.0, 159.5], [0.0, 310.0, 119.5], [0.0, 0.0, 1.0]])
    c2w = look_at(np.array([0.3, -2.0, 1.2]), np.array([0.0, 0.5, 0.8]))
    rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
        o3d.core.Tensor(pixel_corner_intrinsics(K)), o3d.core.Tensor(np.linalg.inv(c2w)), 320, 240
    ).numpy()
    for u, v in ((0, 0), (37, 201), (319, 239)):
        origin, direction = rays[v, u, :3], rays[v, u, 3:]
        pixel, _ = project((origin + 2.5 * direction)[None], K, c2w)
        np.testing.assert_allclose(pixel[0], [u, v], atol=1e-3)
