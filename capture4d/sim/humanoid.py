"""A MuJoCo humanoid (MJCF) built from a fitted SMPL shape, one body per SMPL joint.

The MJCF lives in the Z-up world. Its zero pose is SMPL's zero pose turned upright by
``C = canonical_to_world(0)`` (standing, facing +x, body-left +y), and every body frame
is the world frame at that pose, so a body's world rotation is SMPL's global joint
rotation times ``C.T`` (``capture4d.sim.motion`` converts poses). Each non-root joint
has three hinges about the body's x, y and z axes (in the order ``HINGE_ORDER``),
driven by PD position actuators.

Collision geoms are sized from the shaped mesh, each from the vertices that its joint
dominates in the skinning weights: capsules along the bones (across the body for the
pelvis and chest), a sphere for the head, boxes for the feet with their bottom at the
sole. Body pairs whose geoms already overlap in the zero pose (the thighs, say) do not
collide with each other; every other pair does, and everything collides with the scene.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import torch

from ..body.lbs import BodyModel
from ..body.skeleton import SMPL_JOINTS, SMPL_PARENTS, canonical_to_world

C = canonical_to_world(0.0)  # SMPL canonical (Y up, facing +Z) -> MJCF zero pose (Z up, facing +x)
TIMESTEP = 1 / 240  # s: 8 steps per 30 fps frame, 4 per 60 Hz control step
DENSITY = 1000.0  # kg/m^3, about the body's
ARMATURE = 0.02  # kg m^2 per hinge: keeps light links (hands) stable under stiff PD gains
DAMPING = 1.0  # N m s/rad of passive hinge damping
FRICTION = (1.0, 0.005, 0.0001)  # sliding, torsional, rolling
RADIUS_RANGE = (0.015, 0.2)  # m, sane capsule and sphere radii


def _children(joint: int) -> list[int]:
    return [j for j, parent in enumerate(SMPL_PARENTS) if parent == joint]


def _depth_first(joint: int = 0) -> list[int]:
    return [joint] + [j for child in _children(joint) for j in _depth_first(child)]


# MuJoCo numbers bodies (and lays out qpos) depth-first through the tree: these are the
# SMPL joint indices in MJCF body order (pelvis, left leg, right leg, spine, head, arms).
BODY_ORDER = tuple(_depth_first())
# Hinge order per joint, as Euler angles (intrinsic, first to last). The middle angle
# stays within +-90 degrees and the other two flip by 180 degrees as it passes that
# (gimbal lock), so the middle axis is the one with the least motion: for the arms,
# which stretch along y at rest, the twist about the bone (y); for the legs, spine and
# head, ab/adduction (x), as their flexion (y) passes 90 degrees when sitting or climbing.
_ARM = ("collar", "shoulder", "elbow", "wrist", "hand")
HINGE_ORDER = tuple("xyz" if any(part in name for part in _ARM) else "yxz" for name in SMPL_JOINTS)
HINGES = tuple(f"{SMPL_JOINTS[j]}_{axis}" for j in BODY_ORDER[1:] for axis in HINGE_ORDER[j])


def _axis(joint: int, joints: np.ndarray) -> np.ndarray:
    """Direction of a joint's capsule: its bone, the line across a left/right pair of
    children (pelvis: the hips; chest: the collars), or the parent's bone at a leaf."""
    children = _children(joint)
    if len(children) == 1:
        return joints[children[0]] - joints[joint]
    if children:
        left = next(c for c in children if SMPL_JOINTS[c].startswith("left_"))
        right = next(c for c in children if SMPL_JOINTS[c].startswith("right_"))
        return joints[left] - joints[right]
    return joints[joint] - joints[SMPL_PARENTS[joint]]


def _capsule(points: np.ndarray, direction: np.ndarray, centre: np.ndarray) -> dict[str, np.ndarray]:
    """A capsule along ``direction`` through ``centre``, spanning the points (2nd to 98th
    percentile along it). Its radius is the 75th percentile of their distances to that
    line: surface points near the joints, where the limb narrows, pull the median in."""
    d = direction / np.linalg.norm(direction)
    t = (points - centre) @ d
    radial = np.linalg.norm(points - centre - t[:, None] * d, axis=1)
    radius = np.clip(np.percentile(radial, 75), *RADIUS_RANGE)
    lo, hi = np.percentile(t, [2, 98]) + np.array([radius, -radius])
    if hi - lo < 1e-3:  # shorter than it is wide: a sphere
        return {"type": "sphere", "pos": centre + 0.5 * (lo + hi) * d, "size": [radius]}
    return {"type": "capsule", "fromto": np.r_[centre + lo * d, centre + hi * d], "size": [radius]}


def _sphere(points: np.ndarray) -> dict[str, np.ndarray]:
    centre = points.mean(0)
    radius = np.clip(np.median(np.linalg.norm(points - centre, axis=1)), *RADIUS_RANGE)
    return {"type": "sphere", "pos": centre, "size": [radius]}


def _box(points: np.ndarray, sole: float) -> dict[str, np.ndarray]:
    """The points' bounding box, its bottom lowered or raised to the sole height."""
    lo, hi = points.min(0), points.max(0)
    lo[2] = sole
    return {"type": "box", "pos": 0.5 * (lo + hi), "size": 0.5 * (hi - lo)}


def _geoms(verts: np.ndarray, joints: np.ndarray, weights: np.ndarray) -> list[dict[str, np.ndarray]]:
    """One geom per joint, in the joint's body frame, from the zero-pose mesh and joints."""
    owner = weights.argmax(1)
    geoms = []
    for j, name in enumerate(SMPL_JOINTS):
        points = verts[owner == j] - joints[j]
        if "ankle" in name or "foot" in name:
            side = name.split("_")[0]
            feet = np.isin(owner, [SMPL_JOINTS.index(f"{side}_ankle"), SMPL_JOINTS.index(f"{side}_foot")])
            geoms.append(_box(points, verts[feet, 2].min() - joints[j, 2]))
        elif name == "head":
            geoms.append(_sphere(points))
        else:
            # Along the bone itself, which the limb turns about (a line through the flesh's
            # centroid sinks below the thigh's underside when seated); across the body
            # (pelvis, chest) through the centroid.
            on_bone = len(_children(j)) == 1
            geoms.append(_capsule(points, _axis(j, joints), np.zeros(3) if on_bone else points.mean(0)))
    return geoms


def _fmt(values) -> str:
    return " ".join(f"{v:.10g}" for v in np.atleast_1d(values))


def _overlapping_bodies(xml: str) -> list[tuple[str, str]]:
    """Body pairs in contact in the model's zero pose."""
    mj = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(mj)
    mujoco.mj_forward(mj, data)
    pairs = {tuple(sorted((mj.geom_bodyid[c.geom1], mj.geom_bodyid[c.geom2]))) for c in data.contact[: data.ncon]}
    return [(mj.body(a).name, mj.body(b).name) for a, b in sorted(pairs)]


def humanoid_mjcf(model: BodyModel, betas: np.ndarray, kp: float, kd: float, name: str = "humanoid") -> str:
    """MJCF text of the humanoid for shape ``betas`` (10,), with PD gains ``kp``
    (N m/rad) and ``kd`` (N m s/rad) on every hinge."""
    b = torch.as_tensor(betas, dtype=model.v_template.dtype)
    with torch.no_grad():
        verts = (model.v_template + torch.einsum("vck,k->vc", model.shapedirs, b)).numpy() @ C.T
        joints = model.rest_joints(b).numpy() @ C.T
    geoms = _geoms(verts, joints, model.weights.numpy())

    root = ET.Element("mujoco", model=name)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(root, "option", timestep=_fmt(TIMESTEP), integrator="implicitfast")
    default = ET.SubElement(root, "default")
    ET.SubElement(
        default,
        "joint",
        type="hinge",
        armature=_fmt(ARMATURE),
        damping=_fmt(DAMPING),
        limited="true",
        range=_fmt([-np.pi, np.pi]),
    )
    ET.SubElement(
        default, "geom", contype="1", conaffinity="1", condim="3", friction=_fmt(FRICTION), density=_fmt(DENSITY)
    )
    ET.SubElement(default, "position", kp=_fmt(kp), kv=_fmt(kd), ctrllimited="true", ctrlrange=_fmt([-np.pi, np.pi]))

    bodies = {-1: ET.SubElement(root, "worldbody")}
    for j in BODY_ORDER:
        parent = SMPL_PARENTS[j]
        offset = joints[j] - (joints[parent] if parent >= 0 else 0.0)
        body = ET.SubElement(bodies[parent], "body", name=SMPL_JOINTS[j], pos=_fmt(offset))
        if parent < 0:
            ET.SubElement(body, "freejoint", name="root")
        else:
            for axis in HINGE_ORDER[j]:
                vector = np.eye(3)["xyz".index(axis)]
                ET.SubElement(body, "joint", name=f"{SMPL_JOINTS[j]}_{axis}", axis=_fmt(vector))
        ET.SubElement(
            body,
            "geom",
            {"name": SMPL_JOINTS[j], **{k: (str(v) if k == "type" else _fmt(v)) for k, v in geoms[j].items()}},
        )
        bodies[j] = body

    actuators = ET.SubElement(root, "actuator")
    for hinge in HINGES:
        ET.SubElement(actuators, "position", name=hinge, joint=hinge)

    overlapping = _overlapping_bodies(ET.tostring(root, encoding="unicode"))
    contact = ET.Element("contact")
    for body1, body2 in overlapping:
        ET.SubElement(contact, "exclude", body1=body1, body2=body2)
    root.insert(list(root).index(actuators), contact)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")
