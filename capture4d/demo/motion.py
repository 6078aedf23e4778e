"""The demo performer's motion: a footstep plan turned into SMPL parameters by leg IK.

Feet are planted exactly where the plan puts them (the ground truth has no foot
sliding); the pelvis follows smoothed keys, its height limited so that both legs
can reach their feet; the legs are solved in closed form (two-bone IK, knee
forward), arms swing against the legs while walking, the spine leans while sitting.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from ..body.skeleton import JOINT_INDEX as J, SMPL_PARENTS, canonical_to_world

STEP_TIME = 0.38  # seconds per step
PROGRESS = 0.32  # metres the body advances per step (a foot moves twice that)
FOOT_LATERAL = 0.09  # ankle offset from the walking line
STAND_PELVIS = 0.93  # pelvis height above the ground when standing
SEATED_PELVIS = 0.18  # pelvis above the seat when sitting: the buttocks rest on it
# Seated, the ankles are this far in front of the seat's front edge: under the knees, so
# the thighs rise from the seat over its edge instead of pressing into it.
SEATED_FEET_M = 0.10
# The performer turns this far in front of the seated stance (toes clear of the chair), then steps back.
SEAT_APPROACH_M = 0.15
SWING_LIFT_M = 0.10  # a swinging foot's lift above the straight line between its footholds
# Onto a step the foot rises in the first 1/STEP_RISE of its swing (off one, in the last): toes clear the edge.
STEP_RISE = 3.0
REACH = 0.975  # fraction of the leg's length it may extend to


@dataclass
class FootSwing:
    start: float
    end: float
    from_pos: np.ndarray
    to_pos: np.ndarray
    from_yaw: float
    to_yaw: float


@dataclass
class Plan:
    """Footsteps, pelvis keys and labelled phases, built by the motion script below."""

    ankle_height: float
    feet: dict[str, tuple[np.ndarray, float]] = field(default_factory=dict)  # current ankle pos, yaw
    swings: dict[str, list[FootSwing]] = field(default_factory=lambda: {"left": [], "right": []})
    keys: list[tuple[float, np.ndarray, float, float]] = field(default_factory=list)  # t, pelvis, yaw, lean
    phases: list[tuple[float, float, str]] = field(default_factory=list)
    t: float = 0.0
    contact_markers: tuple[int, int] = (0, 1)  # the markers the performer starts and ends on

    def place(self, xy, yaw, ground=0.0):
        for side, sign in (("left", 1), ("right", -1)):
            lateral = sign * FOOT_LATERAL * np.array([-np.sin(yaw), np.cos(yaw)])
            self.feet[side] = (np.array([*(np.asarray(xy) + lateral), ground + self.ankle_height]), yaw)
        self.key(STAND_PELVIS)

    def centre(self) -> np.ndarray:
        return 0.5 * (self.feet["left"][0] + self.feet["right"][0])

    def yaw(self) -> float:
        a, b = self.feet["left"][1], self.feet["right"][1]
        return a + 0.5 * np.angle(np.exp(1j * (b - a)))

    def key(self, height: float, lean: float = 0.0, pelvis_xy=None, t=None):
        c = self.centre()
        xy = c[:2] if pelvis_xy is None else np.asarray(pelvis_xy)
        ground = min(self.feet["left"][0][2], self.feet["right"][0][2]) - self.ankle_height
        self.keys.append((self.t if t is None else t, np.array([*xy, ground + height]), self.yaw(), lean))

    def step(self, side: str, xy, yaw: float, ground: float = 0.0, duration: float = STEP_TIME):
        pos, old_yaw = self.feet[side]
        new = np.array([*xy, ground + self.ankle_height])
        self.swings[side].append(FootSwing(self.t, self.t + duration, pos, new, old_yaw, yaw))
        self.feet[side] = (new, yaw)
        self.t += duration
        self.key(STAND_PELVIS)

    def hold(
        self, duration: float, label: str | None = None, height: float = STAND_PELVIS, lean: float = 0.0, pelvis_xy=None
    ):
        start = self.t
        self.key(height, lean, pelvis_xy)
        self.t += duration
        self.key(height, lean, pelvis_xy)
        if label:
            self.phases.append((start, self.t, label))

    def walk_to(self, xy, final_yaw: float | None = None, label: str = "walk"):
        start = self.t
        xy = np.asarray(xy, float)
        delta = xy - self.centre()[:2]
        heading = np.arctan2(delta[1], delta[0])
        self.turn_to(heading)
        dist = np.linalg.norm(delta)
        n = max(int(np.ceil(dist / PROGRESS)), 1)
        direction = delta / max(dist, 1e-9)
        origin = self.centre()[:2]
        lateral = np.array([-np.sin(heading), np.cos(heading)])
        side = "left"
        for k in range(1, n + 1):
            s = k * dist / n
            sign = 1 if side == "left" else -1
            self.step(side, origin + direction * s + sign * FOOT_LATERAL * lateral, heading)
            side = "right" if side == "left" else "left"
        sign = 1 if side == "left" else -1
        self.step(side, xy + sign * FOOT_LATERAL * lateral, heading)  # bring the trailing foot alongside
        if final_yaw is not None:
            self.turn_to(final_yaw)
        self.phases.append((start, self.t, label))

    def turn_to(self, yaw: float):
        """Turn in place in steps of at most 90 degrees, each foot stepping to its new place."""
        current = self.yaw()
        delta = np.angle(np.exp(1j * (yaw - current)))
        n = int(np.ceil(abs(delta) / np.radians(90) - 1e-6))
        centre = self.centre()[:2]
        for k in range(1, n + 1):
            target = current + delta * k / n
            lateral = np.array([-np.sin(target), np.cos(target)])
            first, second = ("left", "right") if delta > 0 else ("right", "left")
            for side in (first, second):
                sign = 1 if side == "left" else -1
                ground = self.feet[side][0][2] - self.ankle_height
                self.step(side, centre + sign * FOOT_LATERAL * lateral, target, ground, 0.25)


# A demo dataset's sequences: (start marker, activities, end marker), one after the other.
# Each goes around the furniture: off the chair the performer walks via a point south of
# the box, and the box is climbed along x, from whichever side the performer comes.
VARIANTS = ((0, ("sit", "climb"), 1), (1, ("climb",), 0), (0, ("sit", "south"), 1))
SOUTH_OF_BOX_M = 0.65  # the waypoint's distance south of the box


def demo_plan(room, ankle_height: float, sole_forward: float = 0.0, variant: int = 0) -> Plan:
    """The demo's script: walk, sit on the chair, stand, step onto the box and off, walk, stand
    (variant 0; the others are ``VARIANTS``).

    The performer starts and ends standing on the contact markers: ``sole_forward`` (how
    far the feet's contact point lies ahead of the ankles) puts the feet, not the ankles,
    on them. ``plan.contact_markers`` are the start's and the end's marker ids.
    """
    first, activities, last = VARIANTS[variant % len(VARIANTS)]
    plan = Plan(ankle_height)
    plan.contact_markers = (first, last)
    seat_lo, seat_hi = room.chair_seat
    step_lo, step_hi = room.step_box
    start, end = room.markers[first][:2], room.markers[last][:2]
    seat_centre = 0.5 * (seat_lo + seat_hi)
    in_front = np.array([seat_centre[0], seat_lo[1] - SEATED_FEET_M])
    box_y = 0.5 * (step_lo[1] + step_hi[1])
    box_west, box_east = np.array([step_lo[0] - 0.28, box_y]), np.array([step_hi[0] + 0.28, box_y])
    if activities[0] == "sit":
        towards = in_front
    else:
        towards = box_west if np.linalg.norm(start - box_west) < np.linalg.norm(start - box_east) else box_east
    start_yaw = np.arctan2(*(towards - start)[::-1])
    plan.place(start - sole_forward * np.array([np.cos(start_yaw), np.sin(start_yaw)]), start_yaw)
    plan.hold(0.4, "stand")
    for activity in activities:
        if activity == "sit":
            _sit(plan, in_front, seat_centre, seat_hi)
        elif activity == "climb":
            _climb(plan, box_west, box_east, step_hi[2])
        else:
            plan.walk_to((0.5 * (step_lo[0] + step_hi[0]), step_lo[1] - SOUTH_OF_BOX_M))
    approach = (end - plan.centre()[:2]) / np.linalg.norm(end - plan.centre()[:2])
    plan.walk_to(end - sole_forward * approach)
    plan.hold(0.6, "stand")
    return plan


def _sit(plan: Plan, in_front, seat_centre, seat_hi) -> None:
    """Walk to the chair, turn, back up to it, sit down, sit, and stand up."""
    plan.walk_to(in_front - [0, SEAT_APPROACH_M], final_yaw=-np.pi / 2)
    for side, sign in (("left", 1), ("right", -1)):  # back up to the chair (facing -y, the left foot is at +x)
        plan.step(side, in_front + [sign * FOOT_LATERAL, 0], -np.pi / 2, duration=0.35)
    # Sit: lean forward while the pelvis moves back over the seat and down; then sit upright.
    seated_xy = np.array([seat_centre[0], seat_centre[1] + 0.02])
    seated_height = seat_hi[2] + SEATED_PELVIS
    t0 = plan.t
    plan.key(STAND_PELVIS)
    plan.t += 0.5
    plan.key(0.80, 0.45, 0.5 * (plan.centre()[:2] + seated_xy))
    plan.t += 0.5
    plan.key(seated_height, 0.15, seated_xy)
    plan.phases.append((t0, plan.t, "sit_down"))
    plan.hold(0.9, "sit", seated_height, 0.1, seated_xy)
    t0 = plan.t
    plan.t += 0.5
    plan.key(0.80, 0.5, 0.5 * (plan.centre()[:2] + seated_xy))
    plan.t += 0.5
    plan.key(STAND_PELVIS)
    plan.phases.append((t0, plan.t, "stand_up"))


def _climb(plan: Plan, box_west, box_east, top: float) -> None:
    """Step onto the box from the nearer of its west and east sides, then off the other, along x."""
    near = (
        box_west
        if np.linalg.norm(plan.centre()[:2] - box_west) <= np.linalg.norm(plan.centre()[:2] - box_east)
        else box_east
    )
    plan.walk_to(tuple(near))
    t0 = plan.t
    heading = plan.yaw()
    forward = np.array([np.cos(heading), np.sin(heading)])
    lateral = FOOT_LATERAL * np.array([-forward[1], forward[0]])
    centre = plan.centre()[:2]
    for along, ground in ((0.50, top), (1.16, 0.0)):
        plan.step("left", centre + along * forward + lateral, heading, ground, 0.5)
        plan.step("right", centre + along * forward - lateral, heading, ground, 0.5)
        if ground:
            plan.hold(0.2)
    plan.phases.append((t0, plan.t, "climb"))


def _smoothstep(s):
    s = np.clip(s, 0, 1)
    return s * s * (3 - 2 * s)


def _feet_at(plan: Plan, side: str, times: np.ndarray):
    """Ankle position and yaw of one foot per frame: planted, or swinging on an arc."""
    swings = plan.swings[side]
    first = swings[0] if swings else None
    pos = np.tile(first.from_pos if first else plan.feet[side][0], (len(times), 1))
    yaw = np.full(len(times), first.from_yaw if first else plan.feet[side][1])
    for swing in swings:
        after = times >= swing.end
        pos[after] = swing.to_pos
        yaw[after] = swing.to_yaw
        during = (times >= swing.start) & (times < swing.end)
        s = (times[during] - swing.start) / (swing.end - swing.start)
        e = _smoothstep(s)[:, None]
        p = swing.from_pos + e * (swing.to_pos - swing.from_pos)
        # Up early onto a step, down late off it: the foot clears the edge either way.
        climbing = swing.to_pos[2] >= swing.from_pos[2]
        rise = _smoothstep(np.clip(STEP_RISE * s if climbing else STEP_RISE * s - (STEP_RISE - 1), 0, 1))
        p[:, 2] = swing.from_pos[2] + rise * (swing.to_pos[2] - swing.from_pos[2]) + SWING_LIFT_M * np.sin(np.pi * s)
        pos[during] = p
        dyaw = np.angle(np.exp(1j * (swing.to_yaw - swing.from_yaw)))
        yaw[during] = swing.from_yaw + e[:, 0] * dyaw
    return pos, yaw


def _interp_keys(plan: Plan, times: np.ndarray, fps: float):
    t = np.array([k[0] for k in plan.keys])
    order = np.argsort(t, kind="stable")
    t = t[order]
    pelvis = np.array([plan.keys[i][1] for i in order])
    yaw = np.unwrap(np.array([plan.keys[i][2] for i in order]))
    lean = np.array([plan.keys[i][3] for i in order])
    sigma = 0.12 * fps
    out = [gaussian_filter1d(np.interp(times, t, pelvis[:, k]), sigma, mode="nearest") for k in range(3)]
    return (
        np.stack(out, 1),
        gaussian_filter1d(np.interp(times, t, yaw), sigma, mode="nearest"),
        gaussian_filter1d(np.interp(times, t, lean), sigma, mode="nearest"),
    )


def _frame_rotation(bone: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Orthonormal frame whose first axis is ``bone`` and second is ``forward`` made orthogonal."""
    b = bone / np.linalg.norm(bone)
    f = forward - (forward @ b) * b
    f /= np.linalg.norm(f)
    return np.stack([b, f, np.cross(b, f)], axis=1)


def solve_motion(plan: Plan, rest_joints: np.ndarray, fps: float) -> dict[str, np.ndarray]:
    """SMPL parameters (axis-angle, world Z up) that realise the plan frame by frame."""
    n = int(round(plan.t * fps))
    times = np.arange(n) / fps
    pelvis, yaw, lean = _interp_keys(plan, times, fps)
    feet = {side: _feet_at(plan, side, times) for side in ("left", "right")}
    parents = SMPL_PARENTS
    offsets = rest_joints - rest_joints[list(parents)]
    offsets[0] = rest_joints[0]
    legs = {}
    for side in ("left", "right"):
        hip, knee, ankle = J[f"{side}_hip"], J[f"{side}_knee"], J[f"{side}_ankle"]
        legs[side] = (hip, knee, ankle, np.linalg.norm(offsets[knee]), np.linalg.norm(offsets[ankle]))
    # Limit the pelvis height so that both ankles stay within reach.
    for side, (hip, _knee, _ankle, l1, l2) in legs.items():
        for i in range(n):
            r = canonical_to_world(yaw[i])
            hip_xy = pelvis[i, :2] + (r @ offsets[hip])[:2]
            horizontal = np.linalg.norm(feet[side][0][i, :2] - hip_xy)
            reach = REACH * (l1 + l2)
            if horizontal < reach:
                top = feet[side][0][i, 2] + np.sqrt(reach**2 - horizontal**2) - (r @ offsets[hip])[2]
                pelvis[i, 2] = min(pelvis[i, 2], top)

    rot = np.tile(np.eye(3), (n, 24, 1, 1))
    walking = np.zeros(n)
    for start, end, label in plan.phases:
        if label == "walk":
            walking[(times >= start) & (times < end)] = 1.0
    walking = gaussian_filter1d(walking, 0.15 * fps)
    for i in range(n):
        r_world = canonical_to_world(yaw[i])
        rot[i, 0] = r_world
        # Spine lean: flexion spread over the three spine joints (positive x tilts forward).
        for j in ("spine1", "spine2", "spine3"):
            rot[i, J[j]] = Rotation.from_rotvec([lean[i] / 3, 0, 0]).as_matrix()
        swing = feet["left"][0][i] - feet["right"][0][i]
        phase = (swing[:2] @ np.array([np.cos(yaw[i]), np.sin(yaw[i])])) / 0.3
        for side, sign in (("left", 1), ("right", -1)):
            arm_swing = -sign * 0.35 * np.clip(phase, -1, 1) * walking[i]
            rot[i, J[f"{side}_shoulder"]] = (
                Rotation.from_rotvec([-arm_swing, 0, 0]).as_matrix()
                @ Rotation.from_rotvec([0, 0, -sign * 1.25]).as_matrix()
            )
            rot[i, J[f"{side}_elbow"]] = Rotation.from_rotvec([0, -sign * 0.25, 0]).as_matrix()
        glob = _global_rotations(rot[i], parents)
        for side, leg in legs.items():
            glob = _leg_ik(rot[i], glob, pelvis[i], offsets, leg, feet[side][0][i], feet[side][1][i])
    aa = Rotation.from_matrix(rot.reshape(-1, 3, 3)).as_rotvec().reshape(n, 24, 3)
    transl = pelvis - rest_joints[0]
    return {"global_orient": aa[:, 0], "body_pose": aa[:, 1:], "transl": transl, "times": times}


def _leg_ik(
    local: np.ndarray,
    glob: np.ndarray,
    pelvis: np.ndarray,
    offsets: np.ndarray,
    leg: tuple,
    target: np.ndarray,
    foot_yaw: float,
) -> np.ndarray:
    """Set one leg's local rotations in ``local`` (24, 3, 3; in place) so that its ankle reaches
    ``target`` with the knee forward and the foot along ``foot_yaw``; the new global rotations."""
    parents = SMPL_PARENTS
    hip, knee, ankle, l1, l2 = leg
    hip_world = pelvis + glob[0] @ offsets[hip]
    d_vec = target - hip_world
    d = np.clip(np.linalg.norm(d_vec), abs(l1 - l2) + 1e-3, (l1 + l2) * 0.9999)
    u = d_vec / np.linalg.norm(d_vec)
    forward = np.array([np.cos(foot_yaw), np.sin(foot_yaw), 0.0])
    fwd = forward - (forward @ u) * u
    fwd /= np.linalg.norm(fwd)
    cos_a = np.clip((l1**2 + d**2 - l2**2) / (2 * l1 * d), -1, 1)
    knee_world = hip_world + l1 * (cos_a * u + np.sqrt(1 - cos_a**2) * fwd)
    ankle_world = hip_world + d * u
    # Thigh and shin frames: rest bone direction and canonical forward (+Z) -> world.
    thigh = _frame_rotation(knee_world - hip_world, fwd) @ _frame_rotation(offsets[knee], np.array([0, 0, 1.0])).T
    shin = _frame_rotation(ankle_world - knee_world, forward) @ _frame_rotation(offsets[ankle], np.array([0, 0, 1.0])).T
    foot = canonical_to_world(foot_yaw)
    local[hip] = glob[parents[hip]].T @ thigh
    glob = _global_rotations(local, parents)
    local[knee] = glob[parents[knee]].T @ shin
    glob = _global_rotations(local, parents)
    local[ankle] = glob[parents[ankle]].T @ foot
    return _global_rotations(local, parents)


def _global_rotations(local: np.ndarray, parents) -> np.ndarray:
    glob = np.empty_like(local)
    glob[0] = local[0]
    for j in range(1, len(parents)):
        glob[j] = glob[parents[j]] @ local[j]
    return glob
