"""The demo performer's look: skin, hair, a face, a T-shirt, jeans with a belt, shoes with soles.

A real detector needs a person, not a mannequin: with a bald, featureless head BlazePose
could not tell the front from the back, and in 6 % of the frames it swapped left and right.
The look is a procedural texture on the stand-in's rest surface (SMPL canonical space:
Y up, facing +Z, +X the body's left), evaluated per rendered pixel at the point the ray hit,
so a 2 mm eyebrow is as sharp as the camera can see it; the geometry is the model's own.
"""

from __future__ import annotations

import numpy as np

from ..body.skeleton import JOINT_INDEX as J

SKIN = (0.86, 0.64, 0.50)
HAIR = (0.14, 0.09, 0.06)
EYE = (0.06, 0.05, 0.05)
LIPS = (0.66, 0.34, 0.32)
SHIRT = (0.78, 0.20, 0.16)
JEANS = (0.20, 0.28, 0.48)
BELT = (0.25, 0.15, 0.08)
SHOE = (0.12, 0.12, 0.13)
SOLE = (0.88, 0.87, 0.84)

_HEAD = ("neck", "head")
_LEGS = ("left_hip", "right_hip", "left_knee", "right_knee")
_FEET = ("left_ankle", "right_ankle", "left_foot", "right_foot")
_FOREARMS = ("left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hand", "right_hand")


def _noise(points: np.ndarray, cell_m: float, seed: int) -> np.ndarray:
    """Smooth value noise in [-1, 1] over 3D points (trilinear between hashed lattice values)."""
    scaled = points / cell_m
    base = np.floor(scaled).astype(np.int64)
    frac = scaled - base
    frac = frac * frac * (3 - 2 * frac)
    out = np.zeros(len(points))
    for corner in np.ndindex(2, 2, 2):
        lattice = base + np.array(corner)
        h = (lattice * np.array([73856093, 19349663, 83492791])).sum(1) ^ seed
        value = ((h * 2654435761) % 1000003) / 500001.5 - 1.0
        weight = np.prod(np.where(np.array(corner) == 1, frac, 1 - frac), axis=1)
        out += weight * value
    return out


class Look:
    """Colours of the body's surface: ``look(triangles, barycentric)`` gives (N, 3) RGB in 0..1 for
    hit points given by their triangle (into ``faces``) and barycentric coordinates."""

    def __init__(self, v_template: np.ndarray, weights: np.ndarray, faces: np.ndarray, face_points: np.ndarray):
        self.rest = np.asarray(v_template, float)
        self.faces = np.asarray(faces, np.int64)
        # The part a triangle belongs to: the joint that moves its first vertex most.
        self.face_joint = np.argmax(np.asarray(weights)[self.faces[:, 0]], axis=1)
        self.eyes = np.asarray(face_points)[1:3]  # rest positions of the eye keypoints
        self.head = np.asarray(face_points)[0]  # the nose

    def __call__(self, triangles: np.ndarray, barycentric: np.ndarray) -> np.ndarray:
        p = np.einsum("nk,nkc->nc", barycentric, self.rest[self.faces[triangles]])
        joint = self.face_joint[triangles]
        colour = np.tile(np.array(SHIRT), (len(p), 1))
        x, y, z = p.T

        def part(names):
            return np.isin(joint, [J[n] for n in names])

        legs, feet, head = part(_LEGS), part(_FEET), part(_HEAD)
        # Short sleeves: the upper arm's outer half and the forearm are bare.
        arms = part(_FOREARMS) | (part(("left_shoulder", "right_shoulder")) & (np.abs(x) > 0.31))
        colour[arms | head] = SKIN
        # Jeans from the hips down, the shirt tucked in above a belt (pelvis joint at y = -0.22).
        pelvis = joint == J["pelvis"]
        colour[legs | (pelvis & (y < -0.2))] = JEANS
        colour[pelvis & (y >= -0.2) & (y < -0.17)] = BELT
        colour[feet] = SHOE
        colour[feet & (y < -1.155)] = SOLE  # the soles lie at y = -1.17
        # Hair: above a hairline that runs from the forehead down to the nape.
        front = np.clip((z + 0.02) / 0.08, 0, 1)
        hairline = 0.39 + front * (0.505 - 0.39)
        colour[head & (y > hairline) & (joint == J["head"])] = HAIR
        # Eyes, eyebrows and lips on the face.
        face = head & (z > 0.07)
        for eye in self.eyes:
            d = (x - eye[0]) ** 2 / 0.014**2 + (y - eye[1]) ** 2 / 0.008**2
            colour[face & (d < 1)] = EYE
            brow = (np.abs(x - eye[0]) < 0.02) & (np.abs(y - (eye[1] + 0.022)) < 0.005)
            colour[face & brow] = HAIR
        lips = (np.abs(x - self.head[0]) < 0.022) & (np.abs(y - (self.head[1] - 0.035)) < 0.006)
        colour[face & lips] = LIPS
        # Cloth and skin are not flat: a little low-frequency variation in brightness.
        colour *= (1 + 0.06 * _noise(p, 0.03, 7))[:, None]
        return colour
