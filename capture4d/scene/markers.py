"""Contact markers: ArUco squares on the floor, found in the scan's images and
triangulated in the scene world at the scan's known poses.

Each detected corner is triangulated from every image that sees the marker (linear
least squares over the views, then the reprojection error checked), and the marker's
position is the mean of its four corners: the centre of a flat square.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..geometry import dlt, projection_matrices, reprojection_px

DICTIONARY = cv2.aruco.DICT_4X4_50


def marker_image(marker_id: int, side_px: int) -> np.ndarray:
    """The printable marker (uint8, black border included, no white margin)."""
    return cv2.aruco.generateImageMarker(cv2.aruco.getPredefinedDictionary(DICTIONARY), marker_id, side_px)


def detect(image: np.ndarray) -> dict[int, np.ndarray]:
    """Marker id -> its four corners (4, 2) in pixels, in ArUco's order, for an RGB or grey image."""
    grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    parameters = cv2.aruco.DetectorParameters()
    parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(DICTIONARY), parameters)
    corners, ids, _ = detector.detectMarkers(grey)
    if ids is None:
        return {}
    found: dict[int, list[np.ndarray]] = {}
    for marker_id, c in zip(ids.ravel().tolist(), corners):
        found.setdefault(int(marker_id), []).append(c.reshape(4, 2).astype(np.float64))
    # An id seen twice in one image is ambiguous there: drop it rather than guess.
    return {marker_id: c[0] for marker_id, c in found.items() if len(c) == 1}


def _ray_distance(point: np.ndarray, K: np.ndarray, c2w: np.ndarray, uv: np.ndarray) -> float:
    direction = c2w[:3, :3] @ np.linalg.solve(K, [uv[0], uv[1], 1.0])
    direction /= np.linalg.norm(direction)
    offset = point - c2w[:3, 3]
    return float(np.linalg.norm(offset - direction * (offset @ direction)))


def triangulate_markers(
    views: list[tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]]], min_views: int, max_error_px: float
) -> list[dict]:
    """Markers seen in at least ``min_views`` images, from (K, c2w, detections) per image.

    Views whose reprojection error for the marker exceeds ``max_error_px`` (a wrong
    detection) are dropped and the marker re-triangulated. Each result carries the
    position, its corners, the images used, the RMS reprojection error in pixels and the
    RMS distance of the corner rays from the triangulated corners in metres.
    """
    ids = sorted({marker_id for _, _, found in views for marker_id in found})
    markers = []
    for marker_id in ids:
        seen = [i for i, (_, _, found) in enumerate(views) if marker_id in found]
        while len(seen) >= min_views:
            Ks = np.array([views[i][0] for i in seen])
            c2ws = np.array([views[i][1] for i in seen])
            pixels = np.array([views[i][2][marker_id] for i in seen])  # (views, 4, 2)
            P = np.stack([projection_matrices(K, c2w[None])[0] for K, c2w in zip(Ks, c2ws)])[:, None]
            corners = dlt(P, pixels[:, None], np.ones(pixels.shape[:2])[:, None])[0]  # (4, 3)
            errors = np.stack(
                [reprojection_px(corners, K, c2w, uv) for K, c2w, uv in zip(Ks, c2ws, pixels)]
            )  # (views, 4)
            worst = int(errors.mean(1).argmax())
            if errors[worst].mean() <= max_error_px:
                rays = [
                    _ray_distance(corners[k], K, c2w, uv[k]) for K, c2w, uv in zip(Ks, c2ws, pixels) for k in range(4)
                ]
                markers.append(
                    {
                        "id": marker_id,
                        "position": corners.mean(0),
                        "corners": corners,
                        "images": seen,
                        "residual_px": float(np.sqrt((errors**2).mean())),
                        "residual_m": float(np.sqrt(np.mean(np.square(rays)))),
                        "side_m": float(np.linalg.norm(np.roll(corners, 1, 0) - corners, axis=1).mean()),
                    }
                )
                break
            seen.pop(worst)
    return markers
