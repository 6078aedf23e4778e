"""Scene-aware imitation policy: observations and reward (supplementary Sec. 4).

The character's local ("heading") frame has the root (pelvis) at the origin, z up and x
along the root's facing direction ``root_rot @ [1, 0, 0]`` projected on the ground.
Quaternions are (w, x, y, z). Body arrays carry links on the axis before the last, with
the root at link 0.
"""

from __future__ import annotations

import numpy as np

from ..geometry import rot_z

TRACK_WEIGHTS = {"jp": 0.5, "jr": 0.3, "jv": 0.1, "jw": 0.1}  # PHC's weights for eq. 32


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (..., 4) quaternions, w first."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4), w first."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def heading_frame(root_pos: np.ndarray, root_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Yaw (...,) of the root's facing ``root_rot @ [1, 0, 0]`` and the world-to-heading-frame
    4x4 transforms (..., 4, 4): p_local = Rz(-yaw) (p - root_pos). The yaw is ill-defined
    while the facing is vertical (a body lying on its back or front)."""
    root_pos = np.asarray(root_pos, float)
    facing = np.asarray(root_rot, float)[..., :, 0]
    yaw = np.arctan2(facing[..., 1], facing[..., 0])
    inv = rot_z(-yaw)
    transform = np.zeros(yaw.shape + (4, 4))
    transform[..., :3, :3] = inv
    transform[..., :3, 3] = -np.einsum("...ij,...j->...i", inv, root_pos)
    transform[..., 3, 3] = 1.0
    return yaw, transform


def to_heading(points: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """Points (..., N, 3) in the frames of ``transform`` (..., 4, 4) -> (..., N, 3)."""
    return np.asarray(points, float) @ np.swapaxes(transform[..., :3, :3], -1, -2) + transform[..., None, :3, 3]


def _local_features(pos, quat, vel, angvel, root_pos, root_rot) -> np.ndarray:
    """Body states (..., L, 13) in the heading frame of the given root: position (3),
    quaternion with w >= 0 (4), linear (3) and angular (3) velocity."""
    yaw, transform = heading_frame(root_pos, root_rot)
    inv = transform[..., :3, :3]
    half = -0.5 * yaw
    q_inv = np.stack([np.cos(half), np.zeros_like(half), np.zeros_like(half), np.sin(half)], -1)
    q = quat_mul(q_inv[..., None, :], quat)
    q = np.where(q[..., :1] < 0, -q, q)
    rotate = np.swapaxes(inv, -1, -2)
    return np.concatenate([to_heading(pos, transform), q, vel @ rotate, angvel @ rotate], -1)


def proprioception(
    body_pos: np.ndarray, body_quat: np.ndarray, body_vel: np.ndarray, body_angvel: np.ndarray
) -> np.ndarray:
    """Proprioception s (..., 13 L) from world body states (..., L, 3|4|3|3), root = link 0.

    Per link, in the root's heading frame: position relative to the root (3; zero for the
    root itself), rotation as a quaternion (w, x, y, z) with w >= 0 (4), linear velocity
    (3), angular velocity (3); flattened link by link. The root's height is not here: the
    egocentric height map, relative to the root's height, carries it.
    """
    body_quat = np.asarray(body_quat, float)
    feats = _local_features(
        np.asarray(body_pos, float),
        body_quat,
        np.asarray(body_vel, float),
        np.asarray(body_angvel, float),
        np.asarray(body_pos, float)[..., 0, :],
        quat_to_matrix(body_quat[..., 0, :]),
    )
    return feats.reshape(feats.shape[:-2] + (-1,))


def egocentric_heightmap(
    heightmap: dict, root_pos: np.ndarray, yaw: np.ndarray, size_m: float = 2.0, n: int = 11
) -> np.ndarray:
    """The n x n egocentric height map (..., n, n) around roots (..., 3) with headings yaw (...,).

    The grid spans size_m x size_m centred on the root in its heading frame (0.2 m spacing
    by default), so it turns and moves with the body: entry [i, j] samples the local point
    (x = g[j], y = g[i]) with g = linspace(-size_m/2, size_m/2, n), rows along the local y
    axis like the world map's (ny, nx) layout. Each point reads the nearest cell of
    ``heightmap`` (keys height (ny, nx), x (nx,), y (ny,), cell_m, floor_z); cells without
    a surface (NaN) and points off the map read floor_z. Values are heights relative to the
    root: surface z - root z.
    """
    root_pos = np.asarray(root_pos, float)
    yaw = np.asarray(yaw, float)
    grid = np.linspace(-size_m / 2, size_m / 2, n)
    gx, gy = np.meshgrid(grid, grid, indexing="xy")
    c, s = np.cos(yaw)[..., None, None], np.sin(yaw)[..., None, None]
    wx = root_pos[..., 0, None, None] + c * gx - s * gy
    wy = root_pos[..., 1, None, None] + s * gx + c * gy
    return surface_height(heightmap, wx, wy) - root_pos[..., 2, None, None]


def surface_height(heightmap: dict, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The nearest cell's height under world points (x, y); no surface (NaN) and off the
    map read the floor."""
    floor = float(heightmap["floor_z"])
    height = np.where(np.isfinite(heightmap["height"]), heightmap["height"], floor)
    cell = float(heightmap["cell_m"])
    ix = np.rint((np.asarray(x) - float(heightmap["x"][0])) / cell).astype(int)
    iy = np.rint((np.asarray(y) - float(heightmap["y"][0])) / cell).astype(int)
    ny, nx = height.shape
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    return np.where(inside, height[np.clip(iy, 0, ny - 1), np.clip(ix, 0, nx - 1)], floor)


def target_states(
    ref_pos: np.ndarray,
    ref_quat: np.ndarray,
    ref_vel: np.ndarray,
    ref_angvel: np.ndarray,
    t: int,
    root_pos: np.ndarray,
    root_rot: np.ndarray,
) -> np.ndarray:
    """Target states (3, 13 L): reference frames t, t+1, t+2 (clamped at the clip's last
    frame) of world body arrays (N, L, ·), each laid out as ``proprioception`` but in the
    heading frame of the *simulated* root (root_pos (3,), root_rot (3, 3)). Pass t = the
    reference frame the coming simulation step should reach (the paper's T)."""
    frames = np.minimum(t + np.arange(3), len(ref_pos) - 1)
    feats = _local_features(
        np.asarray(ref_pos, float)[frames],
        np.asarray(ref_quat, float)[frames],
        np.asarray(ref_vel, float)[frames],
        np.asarray(ref_angvel, float)[frames],
        np.broadcast_to(root_pos, (3, 3)),
        np.broadcast_to(root_rot, (3, 3, 3)),
    )
    return feats.reshape(3, -1)


def tracking_reward(sim: dict, ref: dict, weights: dict = TRACK_WEIGHTS) -> np.ndarray:
    """Tracking reward (eq. 32) per frame (T,) of simulated vs reference body states.

    ``sim`` and ``ref`` hold world arrays ``pos`` (T, L, 3), ``quat`` (T, L, 4), ``vel``
    (T, L, 3), ``angvel`` (T, L, 3). As in PHC's compute_imitation_reward, each squared
    norm is a mean: ||p̂ - p||^2 = mean over links and the 3 coordinates of the squared
    difference (likewise v, ω), and ||q̂ ⊖ q||^2 = mean over links of θ^2 with θ in [0, π]
    the angle of the relative rotation q̂ q*. Then
    r = w_jp e^{-100 e_p} + w_jr e^{-10 e_q} + w_jv e^{-0.1 e_v} + w_jω e^{-0.1 e_ω},
    whose maximum, for identical motions, is the sum of the weights (1.0 by default).
    """
    rel = quat_mul(np.asarray(ref["quat"], float), np.asarray(sim["quat"], float) * [1, -1, -1, -1])
    angle = 2 * np.arctan2(np.linalg.norm(rel[..., 1:], axis=-1), np.abs(rel[..., 0]))
    e_p = ((np.asarray(ref["pos"]) - sim["pos"]) ** 2).mean((-1, -2))
    e_v = ((np.asarray(ref["vel"]) - sim["vel"]) ** 2).mean((-1, -2))
    e_w = ((np.asarray(ref["angvel"]) - sim["angvel"]) ** 2).mean((-1, -2))
    return (
        weights["jp"] * np.exp(-100 * e_p)
        + weights["jr"] * np.exp(-10 * (angle**2).mean(-1))
        + weights["jv"] * np.exp(-0.1 * e_v)
        + weights["jw"] * np.exp(-0.1 * e_w)
    )


def jitter_penalty(actions: np.ndarray) -> np.ndarray:
    """Jitter penalty (eq. 33) per frame (T,): ||a_t - a_{t-1}||^2 of actions (T, A); 0 at t = 0."""
    actions = np.asarray(actions, float)
    out = np.zeros(len(actions))
    out[1:] = ((actions[1:] - actions[:-1]) ** 2).sum(-1)
    return out


def imitation_reward(sim: dict, ref: dict, actions: np.ndarray, weights: dict = TRACK_WEIGHTS) -> np.ndarray:
    """Total reward (eq. 31) per frame: tracking reward minus jitter penalty."""
    return tracking_reward(sim, ref, weights) - jitter_penalty(actions)
