"""A procedural furnished room with non-repeating textures that SIFT can match.

Every object is a union of axis-aligned boxes. Each object carries one texture per
box-face orientation, generated from seeded multi-octave noise at 5 mm per texel and
laid over the object's extent, so no two surfaces look alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..scene.markers import marker_image

TEXEL_M = 0.005
MARKER_SIDE_M = 0.30  # printed ArUco markers on the floor (black square, without the white margin)
SEAT_TOP_M = 0.38  # the chair's seat height: the performer's knees (0.44 m) stay above it when seated
# Matte print in room light: far from the laser spot's saturated white, so the sync cue
# stays the brightest small spot in view (capture4d.views.sync), yet plenty for ArUco.
PRINT_BLACK, PRINT_WHITE = 0.30, 0.70


@dataclass
class SceneObject:
    name: str
    boxes: list[tuple[np.ndarray, np.ndarray]]  # (min corner, max corner) per box
    colours: tuple[tuple[float, float, float], tuple[float, float, float]]
    textures: list[np.ndarray] = field(default_factory=list)  # per axis 0, 1, 2: (H, W, 3) float
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices and outward-facing triangles of all boxes."""
        verts: list[np.ndarray] = []
        faces: list[np.ndarray] = []
        for lo, hi in self.boxes:
            v, f = _box(lo, hi)
            faces.append(f + sum((len(x) for x in verts), 0))
            verts.append(v)
        return np.concatenate(verts), np.concatenate(faces)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.min([b[0] for b in self.boxes], axis=0)
        hi = np.max([b[1] for b in self.boxes], axis=0)
        return lo, hi


@dataclass
class Room:
    objects: list[SceneObject]
    size: tuple[float, float, float]
    markers: dict[int, np.ndarray]  # marker id -> position on the floor (scene world)
    chair_seat: tuple[np.ndarray, np.ndarray]
    step_box: tuple[np.ndarray, np.ndarray]
    bed: tuple[np.ndarray, np.ndarray]

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        verts: list[np.ndarray] = []
        faces: list[np.ndarray] = []
        for obj in self.objects:
            v, f = obj.mesh()
            faces.append(f + sum((len(x) for x in verts), 0))
            verts.append(v)
        return np.concatenate(verts), np.concatenate(faces)


def _box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    # Quads as corner indices (bit 2 = x, bit 1 = y, bit 0 = z), wound counter-clockwise seen from outside.
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = []
    for a, b, c, d in quads:
        faces += [(a, b, c), (a, c, d)]
    return corners, np.array(faces)


def noise_texture(rng: np.random.Generator, height: int, width: int, colours) -> np.ndarray:
    """Multi-octave value noise in two colours, with a luminance modulation, in [0, 1]."""

    def octaves(weights):
        total = np.zeros((height, width), np.float32)
        for cells_m, weight in weights:
            step = max(int(round(cells_m / TEXEL_M)), 1)
            coarse = rng.standard_normal((height // step + 2, width // step + 2)).astype(np.float32)
            total += (
                weight
                * cv2.resize(coarse, (width + 2 * step, height + 2 * step), interpolation=cv2.INTER_CUBIC)[
                    step : step + height, step : step + width
                ]
            )
        lo, hi = np.percentile(total, [2, 98])
        return np.clip((total - lo) / (hi - lo), 0, 1)

    mix = octaves([(0.30, 1.0), (0.08, 0.8), (0.025, 0.6)])
    luminance = octaves([(0.05, 1.0), (0.015, 0.7)])
    c0, c1 = np.asarray(colours[0], np.float32), np.asarray(colours[1], np.float32)
    colour = c0 * (1 - mix[..., None]) + c1 * mix[..., None]
    return np.clip(colour * (0.55 + 0.6 * luminance[..., None]), 0, 1)


def _texture_object(obj: SceneObject, rng: np.random.Generator) -> None:
    lo, hi = obj.bounds
    obj.origin = lo
    extent = hi - lo
    obj.textures = []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        h = max(int(np.ceil(extent[v] / TEXEL_M)) + 2, 8)
        w = max(int(np.ceil(extent[u] / TEXEL_M)) + 2, 8)
        obj.textures.append(noise_texture(rng, h, w, obj.colours))


def _print_marker(floor: SceneObject, marker_id: int, centre_xy) -> None:
    """Lay ArUco marker ``marker_id`` (capture4d.scene.markers' dictionary), with a white
    margin of one module, into the floor's top texture, centred on ``centre_xy``. Texture
    rows run along +y, so the image is flipped to read correctly from above (x right, y up)."""
    side = int(round(MARKER_SIDE_M / TEXEL_M))
    image = np.flipud(marker_image(marker_id, side)).astype(np.float32) / 255.0
    margin = side // 6
    printed = np.pad(image, margin, constant_values=1.0)
    texture = floor.textures[2]  # top face: columns along x, rows along y from the floor's origin
    col0 = int(round((centre_xy[0] - floor.origin[0]) / TEXEL_M)) - len(printed) // 2
    row0 = int(round((centre_xy[1] - floor.origin[1]) / TEXEL_M)) - len(printed) // 2
    texture[row0 : row0 + len(printed), col0 : col0 + len(printed)] = (
        PRINT_BLACK + (PRINT_WHITE - PRINT_BLACK) * printed[..., None]
    )


def build_room(seed: int = 0, variant: int = 0) -> Room:
    """The demo room: 6 m x 5 m x 2.7 m with a chair, a step box, a bed and a shelf.

    Further scenes of a demo dataset (``variant`` 1, 2, ...) are larger rooms, up to
    1 m longer and 0.4 m deeper, with the same furniture and the second marker further
    east; ``seed`` gives each its own textures."""
    rng = np.random.default_rng(seed)
    sx, sy, sz = 6.0 + 0.5 * (variant % 3), 5.0 + 0.4 * (variant % 2), 2.7
    t = 0.1  # wall thickness
    A = np.array
    objects = [
        SceneObject("floor", [(A([0, 0, -t]), A([sx, sy, 0]))], ((0.55, 0.40, 0.25), (0.85, 0.70, 0.50))),
        SceneObject("ceiling", [(A([0, 0, sz]), A([sx, sy, sz + t]))], ((0.85, 0.85, 0.80), (0.55, 0.60, 0.65))),
        SceneObject("wall_south", [(A([-t, -t, 0]), A([sx + t, 0, sz]))], ((0.80, 0.75, 0.60), (0.35, 0.45, 0.55))),
        SceneObject(
            "wall_north", [(A([-t, sy, 0]), A([sx + t, sy + t, sz]))], ((0.70, 0.80, 0.70), (0.60, 0.30, 0.30))
        ),
        SceneObject("wall_west", [(A([-t, 0, 0]), A([0, sy, sz]))], ((0.85, 0.80, 0.55), (0.30, 0.50, 0.40))),
        SceneObject("wall_east", [(A([sx, 0, 0]), A([sx + t, sy, sz]))], ((0.60, 0.70, 0.85), (0.70, 0.55, 0.35))),
    ]
    # Chair facing -y (the performer sits looking into the room).
    cx, cy, half, top = 1.3, 4.1, 0.24, SEAT_TOP_M
    legs = [
        (A([cx + dx - 0.025, cy + dy - 0.025, 0]), A([cx + dx + 0.025, cy + dy + 0.025, top - 0.04]))
        for dx in (-half + 0.03, half - 0.03)
        for dy in (-half + 0.03, half - 0.03)
    ]
    seat = (A([cx - half, cy - half, top - 0.04]), A([cx + half, cy + half, top]))
    back = (A([cx - half, cy + half - 0.05, top]), A([cx + half, cy + half, 0.95]))
    objects.append(SceneObject("chair", legs + [seat, back], ((0.45, 0.25, 0.15), (0.90, 0.75, 0.40))))
    step = (A([2.4, 3.15, 0.0]), A([3.0, 3.75, 0.25]))
    objects.append(SceneObject("step_box", [step], ((0.25, 0.45, 0.30), (0.85, 0.85, 0.55))))
    bed = (A([4.8, 3.0, 0.0]), A([5.8, 4.95, 0.45]))
    objects.append(SceneObject("bed", [bed], ((0.75, 0.30, 0.35), (0.95, 0.85, 0.80))))
    shelf = (A([0.05, 1.6, 0.0]), A([0.45, 2.8, 1.8]))
    objects.append(SceneObject("shelf", [shelf], ((0.30, 0.30, 0.45), (0.90, 0.60, 0.30))))
    for obj in objects:
        _texture_object(obj, rng)
    markers = {0: A([1.0, 2.4, 0.0]), 1: A([4.0 + 0.25 * (variant % 3), 2.0, 0.0])}
    for marker_id, position in markers.items():
        _print_marker(objects[0], marker_id, position[:2])
    return Room(objects, (sx, sy, sz), markers, seat, step, bed)
