"""Skill plan: the sheet's skill segments with each one's trajectory or target object.

The object of a segment is found in the scene's height map (keys height (ny, nx) with NaN
where there is no surface, x (nx,), y (ny,) cell centres, cell_m, floor_z): a seed cell
under the performer, grown over the connected cells raised above the floor and level with
the seed, boxed from the floor up to that top surface. Every value returned is plain
Python (floats and lists) for ``plan.json``.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from ..io import InputError
from .skills import CLIMB_OFFSET, SKILLS

RAISED_M = 0.1  # a surface counts as an object this far above the floor
LEVEL_M = 0.05  # cells of the top surface lie within this of the seed's height
SEED_RADIUS_M = 0.25  # the seed lies this close (2D) to the body point above it
SUPPORT_RADIUS_M = 1.0  # a supported surface lies this close to the root
SUPPORT_REACH_M = 0.3  # ... and at most this far above the root
SIT_OFFSET = 0.10  # m, sit target above the seat's top centre (paper)
LIE_OFFSET = 0.10  # m, lie/prone target (pelvis) above the surface's centre, as for sit
STAND_CLEARANCE_M = 0.3  # standing point this far out from the long side


def _cells(heightmap: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    gx, gy = np.meshgrid(np.asarray(heightmap["x"], float), np.asarray(heightmap["y"], float), indexing="xy")
    return np.asarray(heightmap["height"], float), gx, gy


def _seed_below(heightmap: dict, xy: np.ndarray, max_z: float) -> tuple[int, int] | None:
    """The raised cell nearest ``xy`` within SEED_RADIUS_M whose surface is below ``max_z``."""
    height, gx, gy = _cells(heightmap)
    dist2 = (gx - xy[0]) ** 2 + (gy - xy[1]) ** 2
    with np.errstate(invalid="ignore"):
        ok = (height > float(heightmap["floor_z"]) + RAISED_M) & (height < max_z) & (dist2 <= SEED_RADIUS_M**2)
    if not ok.any():
        return None
    row, col = np.unravel_index(np.argmin(np.where(ok, dist2, np.inf)), ok.shape)
    return int(row), int(col)


def _seed_support(heightmap: dict, root: np.ndarray, front: np.ndarray) -> tuple[int, int] | None:
    """The highest raised cell in front of the root (half-plane) within SUPPORT_RADIUS_M, at
    most SUPPORT_REACH_M above the root."""
    height, gx, gy = _cells(heightmap)
    dx, dy = gx - root[0], gy - root[1]
    with np.errstate(invalid="ignore"):
        ok = (
            (height > float(heightmap["floor_z"]) + RAISED_M)
            & (height <= root[2] + SUPPORT_REACH_M)
            & (dx**2 + dy**2 <= SUPPORT_RADIUS_M**2)
            & (dx * front[0] + dy * front[1] > 0)
        )
    if not ok.any():
        return None
    row, col = np.unravel_index(np.argmax(np.where(ok, height, -np.inf)), ok.shape)
    return int(row), int(col)


def _rectangle(xy: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-area rectangle (1° steps) around points (N, 2), each grown by ``pad``:
    centre (2,), unit long axis u (2,) and half extents (long, short)."""
    best = None
    for angle in np.radians(np.arange(0.0, 90.0, 1.0)):
        u = np.array([np.cos(angle), np.sin(angle)])
        v = np.array([-u[1], u[0]])
        pu, pv = xy @ u, xy @ v
        lo, hi = np.array([pu.min(), pv.min()]) - pad, np.array([pu.max(), pv.max()]) + pad
        area = np.prod(hi - lo)
        if best is None or area < best[0] - 1e-12:
            best = (area, u, v, lo, hi)
    assert best is not None  # the loop ran
    _, u, v, lo, hi = best
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    centre = mid[0] * u + mid[1] * v
    if half[0] < half[1]:
        u, half = v, half[::-1]
    return centre, u, half


def _object(heightmap: dict, seed: tuple[int, int], came_from: np.ndarray) -> dict:
    """Box, top surface and standing point of the object whose top holds ``seed``."""
    height, gx, gy = _cells(heightmap)
    floor, cell = float(heightmap["floor_z"]), float(heightmap["cell_m"])
    with np.errstate(invalid="ignore"):
        level = (height > floor + RAISED_M) & (np.abs(height - height[seed]) <= LEVEL_M)
    labels, _ = ndimage.label(level)
    top = labels == labels[seed]
    top_z = float(np.median(height[top]))
    centre, u, half = _rectangle(np.stack([gx[top], gy[top]], -1), cell / 2)
    v = np.array([-u[1], u[0]])
    corners = [centre + su * half[0] * u + sv * half[1] * v for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    box = [[float(c[0]), float(c[1]), z] for z in (floor, top_z) for c in corners]
    side = 1.0 if (np.asarray(came_from, float) - centre) @ v >= 0 else -1.0
    stand = centre + side * (half[1] + STAND_CLEARANCE_M) * v
    return {
        "box": box,
        "top_centre": [float(centre[0]), float(centre[1]), top_z],
        "top_z": top_z,
        "standing_point": [float(stand[0]), float(stand[1]), floor],
    }


def _waypoints(root: np.ndarray, start: int, end: int, fps: float) -> dict:
    """The root's 2D path every 0.1 s over frames start..end, times from the segment start."""
    frame_t = (np.arange(start, end + 1) - start) / fps
    times = np.round(0.1 * np.arange(int(frame_t[-1] / 0.1 + 1e-6) + 1), 9)
    path = np.stack([np.interp(times, frame_t, root[start : end + 1, k]) for k in range(2)], -1)
    return {"waypoints": path.tolist(), "waypoint_times": times.tolist()}


def _seed(skill: str, frames: np.ndarray, root: np.ndarray, feet: np.ndarray, heightmap: dict):
    """(frame, seed cell or None, where it was looked for) of a segment's object (see skill_plan)."""
    if skill in ("sit", "lie", "prone"):
        k = frames[np.argmin(root[frames, 2])]
        return k, _seed_below(heightmap, root[k, :2], root[k, 2]), "under the pelvis"
    if skill == "climb":
        k = frames[np.argmax(feet[frames, :, 2].mean(-1))]
        return k, _seed_below(heightmap, feet[k, :, :2].mean(0), feet[k, :, 2].mean() + 0.1), "under the feet"
    k = frames[len(frames) // 2]
    lateral = (feet[frames, 1, :2] - feet[frames, 0, :2]).mean(0)
    return (
        k,
        _seed_support(heightmap, root[k], np.array([-lateral[1], lateral[0]])),
        "within 1 m in front of the root",
    )


def skill_plan(skills: list, root: np.ndarray, feet: np.ndarray, heightmap: dict, fps: float) -> list[dict]:
    """One dict per sheet segment [start_frame, end_frame, skill] (frames inclusive, on the
    clock of ``root`` (T, 3) and ``feet`` (T, 2, 3) (left, right); an end past the motion is
    cut to its last frame). Each has skill, start, end, start_s, end_s and:

    - follow: ``waypoints`` (the root's 2D path every 0.1 s) and ``waypoint_times`` (s
      from the segment's start): the trajectory τ.
    - sit, lie, prone: the object under the pelvis at the frame where it is lowest: seed =
      the nearest raised cell within 0.25 m (2D) below the pelvis.
    - climb: the object under the feet at the frame where their mean height is highest:
      seed = the nearest raised cell within 0.25 m of the feet's mean, below feet + 0.1 m.
    - support: the hands are not known, so seed = the highest raised cell within 1 m of the
      root at the segment's middle frame, in front of it (facing = z x (right - left foot),
      averaged over the segment) and at most 0.3 m above it.

    The object's top surface is the 4-connected region of cells raised more than 0.1 m
    above floor_z and within 0.05 m of the seed's height; ``top_z`` is their median height.
    ``box`` (8 corners: bottom face then top, counter-clockwise from above, corner 0 -> 1
    along the long side) is the minimum-area rectangle around those cells (each cell its
    full width; orientation searched in 1° steps), from floor_z up to top_z; ``top_centre``
    is its top face's centre. ``target``: sit top_centre + 0.10 m; climb + 0.94 m; lie and
    prone + 0.10 m (the pelvis rests about as high above the surface as when sitting);
    support the top_centre itself. Lie and prone also get ``standing_point``: on the floor,
    0.3 m out from the middle of the long side facing the root's position at the segment's
    start. Raises InputError naming the segment and skill when no object is found.
    """
    root, feet = np.asarray(root, float), np.asarray(feet, float)
    return [_segment(i, start, end, skill, root, feet, heightmap, fps) for i, (start, end, skill) in enumerate(skills)]


def _segment(
    i: int, start: int, end: int, skill: str, root: np.ndarray, feet: np.ndarray, heightmap: dict, fps: float
) -> dict:
    """skill_plan's entry for the sheet's segment ``i``."""
    where = f"skill segment {i} [{start}, {end}, {skill}]"
    if skill not in SKILLS:
        raise InputError(f"{where}: unknown skill {skill!r}; expected one of {SKILLS}")
    if start >= len(root):
        raise InputError(f"{where}: starts after the motion's last frame {len(root) - 1}")
    end = min(int(end), len(root) - 1)
    entry = {
        "skill": skill,
        "start": int(start),
        "end": end,
        "start_s": float(start / fps),
        "end_s": float(end / fps),
    }
    if skill == "follow":
        return entry | _waypoints(root, start, end, fps)
    k, seed, found = _seed(skill, np.arange(start, end + 1), root, feet, heightmap)
    if seed is None:
        raise InputError(
            f"{where}: no object {found} at frame {int(k)} in the height map "
            f"(no surface more than {RAISED_M} m above the floor)"
        )
    obj = _object(heightmap, seed, root[start, :2])
    offset = {"sit": SIT_OFFSET, "climb": CLIMB_OFFSET, "lie": LIE_OFFSET, "prone": LIE_OFFSET, "support": 0.0}[skill]
    entry |= {
        "box": obj["box"],
        "top_centre": obj["top_centre"],
        "top_z": obj["top_z"],
        "target": obj["top_centre"][:2] + [obj["top_z"] + offset],
    }
    if skill in ("lie", "prone"):
        entry["standing_point"] = obj["standing_point"]
    return entry
