"""The built-in stand-in body model, generated in SMPL's file layout.

SMPL cannot be redistributed, so demo, tests and benchmarks use this model: the same
24-joint kinematic tree, joint order and parents, Y-up canonical space facing +Z with
+X on the body's left, and the same arrays (``v_template``, ``shapedirs`` with 10
components, ``posedirs``, ``J_regressor``, ``weights``, ``f``, ``kintree_table``).
The surface is a set of capsules and ellipsoids around the bones of a 1.72 m adult;
every array is built deterministically from the tables below, so code written for it
runs unchanged on real SMPL.
"""

from __future__ import annotations

import numpy as np

from .skeleton import JOINT_INDEX as J, NUM_BETAS, NUM_JOINTS, SMPL_JOINTS, SMPL_PARENTS


# Rest joints (metres, Y up, facing +Z, +X to the body's left); soles at y = -1.17.
_REST_JOINTS = {
    "left_hip": (0.07, -0.31, 0.01),
    "spine1": (0.0, -0.11, -0.01),
    "left_knee": (0.10, -0.70, 0.01),
    "spine2": (0.0, 0.02, 0.01),
    "left_ankle": (0.09, -1.09, -0.03),
    "spine3": (0.0, 0.08, 0.03),
    "left_foot": (0.11, -1.14, 0.09),
    "neck": (0.0, 0.29, -0.02),
    "left_collar": (0.07, 0.20, -0.01),
    "head": (0.0, 0.37, 0.02),
    "left_shoulder": (0.17, 0.23, -0.02),
    "left_elbow": (0.43, 0.22, -0.04),
    "left_wrist": (0.68, 0.22, -0.04),
    "left_hand": (0.76, 0.21, -0.05),
}
# The pelvis joint is regressed as this blend of the hip midpoint and spine1.
_PELVIS_HIP_WEIGHT = 0.55


def rest_joints() -> np.ndarray:
    joints = np.zeros((NUM_JOINTS, 3))
    for name, pos in _REST_JOINTS.items():
        joints[J[name]] = pos
        if name.startswith("left_"):
            joints[J["right_" + name[5:]]] = (-pos[0], pos[1], pos[2])
    return _with_pelvis(joints)


def _with_pelvis(joints: np.ndarray) -> np.ndarray:
    hips = 0.5 * (joints[..., J["left_hip"], :] + joints[..., J["right_hip"], :])
    joints[..., 0, :] = _PELVIS_HIP_WEIGHT * hips + (1 - _PELVIS_HIP_WEIGHT) * joints[..., J["spine1"], :]
    return joints


# Capsules: (start joint, end joint or None, end offset from the start/end joint,
# radius at start, radius at end, cross-section scale (x, y, z) applied to the radial offset).
# The segment start -> end rotates with the start joint, as in SMPL.
def _sided(spec):
    left = [s for s in spec if "left" in s[0]]
    mirrored = [
        (s[0].replace("left", "right"), s[1] and s[1].replace("left", "right"), (-s[2][0], s[2][1], s[2][2]), *s[3:])
        for s in left
    ]
    return spec + mirrored


_CAPSULES = _sided(
    [
        ("spine1", "spine2", (0, 0, 0), 0.135, 0.14, (1.0, 1.0, 0.72)),
        ("spine2", "spine3", (0, 0, 0), 0.14, 0.15, (1.0, 1.0, 0.72)),
        ("neck", "head", (0, 0, 0), 0.05, 0.048, (1.0, 1.0, 1.0)),
        ("left_hip", "left_knee", (0, 0, 0), 0.085, 0.058, (1.0, 1.0, 1.0)),
        ("left_knee", "left_ankle", (0, 0, 0), 0.055, 0.038, (1.0, 1.0, 1.0)),
        ("left_ankle", "left_foot", (0.0, -0.04, -0.13), 0.04, 0.04, (1.0, 0.8, 1.0)),
        ("left_foot", None, (0.0, -0.005, 0.07), 0.036, 0.03, (1.15, 0.95, 1.0)),
        ("left_collar", "left_shoulder", (0, 0, 0), 0.055, 0.055, (1.0, 1.0, 1.0)),
        ("left_shoulder", "left_elbow", (0, 0, 0), 0.05, 0.04, (1.0, 1.0, 1.0)),
        ("left_elbow", "left_wrist", (0, 0, 0), 0.04, 0.03, (1.0, 1.0, 1.0)),
        ("left_wrist", "left_hand", (0, 0, 0), 0.03, 0.03, (1.0, 1.0, 0.55)),
        ("left_hand", None, (0.08, -0.01, 0.0), 0.028, 0.02, (1.0, 1.0, 0.5)),
    ]
)
# The foot capsule's start is the heel: ankle + offset (given above as the end offset
# for the ankle part is from the ankle to the heel).
_HEEL_OFFSET = {"left_ankle": (0.0, -0.04, -0.05), "right_ankle": (0.0, -0.04, -0.05)}

# Ellipsoids: (joint, centre offset from the joint, radii).
_ELLIPSOIDS = [
    ("pelvis", (0.0, -0.04, -0.01), (0.165, 0.11, 0.115)),
    ("spine3", (0.0, 0.08, -0.02), (0.175, 0.15, 0.115)),
    ("head", (0.0, 0.08, 0.02), (0.085, 0.115, 0.10)),
]

# Designed positions (offsets from the head joint) of the face keypoints: nose, eyes, ears.
_FACE_POINTS = [
    (0.0, 0.06, 0.12),
    (0.035, 0.10, 0.095),
    (-0.035, 0.10, 0.095),
    (0.085, 0.08, 0.02),
    (-0.085, 0.08, 0.02),
]

_BLEND = 0.2  # fraction of a segment's length over which it blends with its neighbour
_BULGE = 0.15  # outward pose-corrective at a fully bent joint, as a fraction of the radius


def _unit_circle(n: int) -> np.ndarray:
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([np.cos(angles), np.sin(angles)], axis=1)


def _capsule(a: np.ndarray, b: np.ndarray, ra: float, rb: float, scale, n_around=12, n_body=6, n_cap=3):
    """Capsule vertices with, per vertex, its axis parameter t in [0, 1] and radial offset."""
    axis = b - a
    length = np.linalg.norm(axis)
    d = axis / length
    helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(d, helper)
    u /= np.linalg.norm(u)
    w = np.cross(d, u)
    circle = _unit_circle(n_around)
    rings = []  # (t along the axis, extra axial offset, radial factor, radius)
    for k in range(n_cap, 0, -1):  # start hemisphere
        phi = 0.5 * np.pi * k / (n_cap + 1)
        rings.append((0.0, -ra * np.sin(phi), np.cos(phi), ra))
    for k in range(n_body + 1):
        t = k / n_body
        rings.append((t, 0.0, 1.0, (1 - t) * ra + t * rb))
    for k in range(1, n_cap + 1):  # end hemisphere
        phi = 0.5 * np.pi * k / (n_cap + 1)
        rings.append((1.0, rb * np.sin(phi), np.cos(phi), rb))
    scale = np.asarray(scale)
    verts, ts, offsets = [], [], []
    for t, extra, factor, radius in rings:
        radial = (circle[:, :1] * u + circle[:, 1:] * w) * radius * factor * scale
        centre = a + t * axis + extra * d
        verts.append(centre + radial)
        ts.append(np.full(n_around, t))
        offsets.append(radial + extra * d)
    poles = [(a - ra * d * scale, 0.0, -ra * d * scale), (b + rb * d * scale, 1.0, rb * d * scale)]
    verts = np.concatenate(verts + [np.array([p[0] for p in poles])])
    ts = np.concatenate(ts + [np.array([p[1] for p in poles])])
    offsets = np.concatenate(offsets + [np.array([p[2] for p in poles])])
    n_rings = len(rings)
    faces = []
    for r in range(n_rings - 1):
        for i in range(n_around):
            j = (i + 1) % n_around
            p, q = r * n_around + i, r * n_around + j
            faces += [(p, p + n_around, q), (q, p + n_around, q + n_around)]
    start_pole, end_pole = n_rings * n_around, n_rings * n_around + 1
    last = (n_rings - 1) * n_around
    for i in range(n_around):
        j = (i + 1) % n_around
        faces += [(start_pole, j, i), (end_pole, last + i, last + j)]
    # Orient faces outward: the normal must point away from the axis.
    faces = np.array(faces)
    return verts, ts, offsets, _orient_outward(verts, faces, a, b)


def _orient_outward(verts, faces, a, b):
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    centroid = tri.mean(axis=1)
    d = (b - a) / np.linalg.norm(b - a)
    s = np.clip(((centroid - a) @ d) / np.linalg.norm(b - a), 0, 1)
    outward = centroid - (a + s[:, None] * (b - a))
    flip = np.einsum("ij,ij->i", normal, outward) < 0
    faces = faces.copy()
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return faces


def _ellipsoid(centre: np.ndarray, radii, n_lat=10, n_lon=16):
    verts = [centre + np.array([0.0, -radii[1], 0.0])]
    for k in range(1, n_lat):
        theta = np.pi * k / n_lat
        ring = _unit_circle(n_lon)
        y = -np.cos(theta)
        r = np.sin(theta)
        verts += list(
            centre
            + np.stack([ring[:, 0] * r * radii[0], np.full(n_lon, y * radii[1]), ring[:, 1] * r * radii[2]], axis=1)
        )
    verts.append(centre + np.array([0.0, radii[1], 0.0]))
    verts = np.array(verts)
    faces = []
    top = len(verts) - 1
    for i in range(n_lon):
        j = (i + 1) % n_lon
        faces.append((0, 1 + i, 1 + j))
        faces.append((top, 1 + (n_lat - 2) * n_lon + j, 1 + (n_lat - 2) * n_lon + i))
    for r in range(n_lat - 2):
        for i in range(n_lon):
            j = (i + 1) % n_lon
            p, q = 1 + r * n_lon + i, 1 + r * n_lon + j
            faces += [(p, p + n_lon, q), (q, p + n_lon, q + n_lon)]
    faces = np.array(faces)
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, tri.mean(axis=1) - centre) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return verts, faces


def _shape_basis(joints: np.ndarray):
    """Joint displacements (10, 24, 3) and per-part radius factors for each shape component."""
    centre = joints[J["pelvis"]]
    d_joints = np.zeros((NUM_BETAS, NUM_JOINTS, 3))
    radius = np.zeros((NUM_BETAS, 4))  # factor per region: torso, head, arms, legs
    legs = [J[n] for n in SMPL_JOINTS if any(k in n for k in ("knee", "ankle", "foot"))]
    arms = [J[n] for n in SMPL_JOINTS if any(k in n for k in ("elbow", "wrist", "hand"))]
    upper = [
        J[n]
        for n in SMPL_JOINTS
        if any(k in n for k in ("spine3", "neck", "head", "collar", "shoulder", "elbow", "wrist", "hand"))
    ]
    side = np.sign(joints[:, 0])
    # 0 stature: everything 5% larger about the pelvis.
    d_joints[0] = 0.05 * (joints - centre)
    radius[0] = 0.05
    # 1 weight: thicker everywhere, slightly wider hips and shoulders.
    d_joints[1, :, 0] = 0.02 * side
    radius[1] = (0.12, 0.04, 0.10, 0.10)
    # 2 leg length.
    for j in legs:
        d_joints[2, j, 1] = -0.04 if "knee" in SMPL_JOINTS[j] else -0.08
    # 3 shoulder width.
    for j in upper:
        if "collar" in SMPL_JOINTS[j]:
            d_joints[3, j, 0] = 0.01 * side[j]
        elif side[j] != 0:
            d_joints[3, j, 0] = 0.025 * side[j]
    # 4 arm length.
    for j in arms:
        d_joints[4, j, 0] = side[j] * (0.025 if "elbow" in SMPL_JOINTS[j] else 0.05)
    # 5 torso length.
    for j in upper:
        d_joints[5, j, 1] = 0.01 if "spine3" in SMPL_JOINTS[j] else 0.03
    # 6 head size.
    radius[6, 1] = 0.08
    # 7 hip width.
    for name in ("hip", "knee", "ankle", "foot"):
        for s in ("left_", "right_"):
            d_joints[7, J[s + name], 0] = 0.015 * side[J[s + name]]
    # 8 belly.
    radius[8, 0] = 0.15
    # 9 limb thickness.
    radius[9, 2:] = 0.12
    d_joints = _with_pelvis(d_joints)
    return d_joints, radius


def _region(joint_name: str) -> int:
    if joint_name in ("head", "neck"):
        return 1
    if any(k in joint_name for k in ("shoulder", "elbow", "wrist", "hand")):
        return 2
    if any(k in joint_name for k in ("hip", "knee", "ankle", "foot")):
        return 3
    return 0


def _part_skinning(
    t: np.ndarray,
    offsets: np.ndarray,
    anchor_a: int,
    anchor_b: int | None,
    region: int,
    blend: bool,
    d_joints: np.ndarray,
    radius_basis: np.ndarray,
):
    """Skinning weights (V, 24), shape directions (V, 3, 10) and pose correctives of one part
    whose vertices lie at axis parameter ``t`` from joint a to b, ``offsets`` from the axis."""
    parent = SMPL_PARENTS[anchor_a]
    zero = np.zeros(len(t))
    blend_start = np.clip((_BLEND - t) / _BLEND, 0, 1) * 0.5 if blend and parent >= 0 else zero
    blend_end = np.clip((t - 1 + _BLEND) / _BLEND, 0, 1) * 0.5 if blend and anchor_b is not None else zero
    w = np.zeros((len(t), NUM_JOINTS))
    w[:, anchor_a] = 1.0 - blend_start - blend_end
    if parent >= 0:
        w[:, parent] += blend_start
    if anchor_b is not None:
        w[:, anchor_b] += blend_end
    # Shape: the axis point follows its joints, the radial offset scales per region.
    d_end = d_joints[:, anchor_b if anchor_b is not None else anchor_a]
    sd = (1 - t)[:, None, None] * d_joints[:, anchor_a][None] + t[:, None, None] * d_end[None]
    sd = sd + offsets[:, None, :] * radius_basis[:, region][None, :, None]
    # Pose correctives: an outward bulge where a vertex spans a bent joint,
    # (1 - cos angle) times the bulge, which is linear in the diagonal of (R - I).
    pd = np.zeros((len(t), 3, 9 * (NUM_JOINTS - 1)))
    outward = _BULGE * offsets
    for bent, amount in ((anchor_a, blend_start), (anchor_b, blend_end)):
        if bent is None or bent == 0 or not amount.any():
            continue
        for diag in (0, 4, 8):
            pd[:, :, 9 * (bent - 1) + diag] -= amount[:, None] * outward
    return w, np.transpose(sd, (0, 2, 1)), pd


def _regressor(rings: dict[int, np.ndarray], n_verts: int) -> np.ndarray:
    """The joint regressor: each joint the mean of its ring; the pelvis between hips and spine."""
    regressor = np.zeros((NUM_JOINTS, n_verts))
    for joint, ring in rings.items():
        regressor[joint, ring] = 1.0 / len(ring)
    hips = 0.5 * (regressor[J["left_hip"]] + regressor[J["right_hip"]])
    regressor[0] = _PELVIS_HIP_WEIGHT * hips + (1 - _PELVIS_HIP_WEIGHT) * regressor[J["spine1"]]
    missing = [SMPL_JOINTS[j] for j in range(NUM_JOINTS) if not regressor[j].any()]
    assert not missing, f"stand-in: no regressor ring for {missing}"
    return regressor


def _landmarks(v_template: np.ndarray, weights: np.ndarray, joints: np.ndarray) -> tuple[list, list]:
    """The face's COCO vertices, and each foot's big toe, small toe and heel vertices."""
    head = J["head"]
    head_verts = np.where(weights[:, head] > 0.99)[0]
    face = [
        head_verts[np.argmin(np.linalg.norm(v_template[head_verts] - (joints[head] + p), axis=1))] for p in _FACE_POINTS
    ]
    feet = []
    for side, medial in (("left", -1.0), ("right", 1.0)):  # the midline is at -x of the left foot
        foot_verts = np.where(weights[:, [J[f"{side}_ankle"], J[f"{side}_foot"]]].sum(1) > 0.99)[0]
        low = foot_verts[v_template[foot_verts, 1] < v_template[foot_verts, 1].min() + 0.01]
        front = low[v_template[low, 2] > v_template[low, 2].max() - 0.025]
        toes = front[np.argsort(medial * v_template[front, 0])]
        feet += [toes[-1], toes[0], low[np.argmin(v_template[low, 2])]]  # big toe, small toe, heel
    return face, feet


def build_standin() -> dict[str, np.ndarray]:
    """All arrays of the stand-in model, as an SMPL ``.npz`` would hold them."""
    joints = rest_joints()
    d_joints, radius_basis = _shape_basis(joints)
    verts, faces, weights, shapedirs, posedirs = [], [], [], [], []
    regressor_rings: dict[int, np.ndarray] = {}
    n_verts = 0

    def add_part(v, f, anchor_a, anchor_b, t, offsets, region, blend=True):
        """Append one part; ``t`` is the axis parameter of each vertex from joint a to b."""
        nonlocal n_verts
        w, sd, pd = _part_skinning(t, offsets, anchor_a, anchor_b, region, blend, d_joints, radius_basis)
        verts.append(v)
        faces.append(f + n_verts)
        weights.append(w)
        shapedirs.append(sd)
        posedirs.append(pd)
        n_verts += len(v)
        return n_verts - len(v)

    rings_per_cap, ring_size, body_rings = 3, 12, 6
    for start, end, end_offset, ra, rb, scale in _CAPSULES:
        a_joint = J[start]
        if end is None:
            a = joints[a_joint]
            b = a + np.array(end_offset)
            b_joint = None
        else:
            b_joint = J[end]
            a = joints[a_joint] + np.array(_HEEL_OFFSET.get(start, (0.0, 0.0, 0.0)))
            b = joints[b_joint]
        v, t, offsets, f = _capsule(a, b, ra, rb, scale, ring_size, body_rings, rings_per_cap)
        first = add_part(v, f, a_joint, b_joint, t, offsets, _region(start))
        # A joint is regressed as the mean of a ring centred on it (rest and shaped alike).
        if start not in _HEEL_OFFSET:
            regressor_rings.setdefault(a_joint, first + rings_per_cap * ring_size + np.arange(ring_size))
        if b_joint is not None:
            end_ring = first + (rings_per_cap + body_rings) * ring_size + np.arange(ring_size)
            regressor_rings.setdefault(b_joint, end_ring)
    for joint_name, offset, radii in _ELLIPSOIDS:
        joint = J[joint_name]
        v, f = _ellipsoid(joints[joint] + np.array(offset), radii)
        add_part(v, f, joint, None, np.zeros(len(v)), v - joints[joint], _region(joint_name), blend=False)

    v_template = np.concatenate(verts)
    face, feet = _landmarks(v_template, np.concatenate(weights), joints)
    return {
        "v_template": v_template,
        "shapedirs": np.concatenate(shapedirs),
        "posedirs": np.concatenate(posedirs),
        "J_regressor": _regressor(regressor_rings, len(v_template)),
        "weights": np.concatenate(weights),
        "f": np.concatenate(faces).astype(np.uint32),
        "kintree_table": np.array(
            [[2**32 - 1 if p < 0 else p for p in SMPL_PARENTS], list(range(NUM_JOINTS))], dtype=np.int64
        ),
        "coco_face_vertices": np.array(face, dtype=np.int64),
        "foot_keypoint_vertices": np.array(feet, dtype=np.int64),
    }
