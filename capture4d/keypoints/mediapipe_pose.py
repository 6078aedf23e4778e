"""The ``mediapipe`` detector: MediaPipe's BlazePose (legacy ``solutions.pose``).

mediapipe 0.10.21 is the last release whose wheel carries its models, so nothing is
downloaded at run time. One person, tracked from frame to frame (video mode); its 33
landmarks are mapped to COCO-17 and the feet (its heel and foot index, the tip of the
foot, stand for the heel and big toe; it has no small toe) with the landmark's visibility
as the confidence,
the person box is the landmarks' extent with a margin, and the person mask is
BlazePose's segmentation.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..logs import Progress

# BlazePose landmark index of each keypoint (KEYPOINTS layout); None: BlazePose has none.
BLAZEPOSE_TO_KEYPOINTS = (0, 2, 5, 7, 8, 11, 12, 13, 14, 15, 16, 23, 24, 25, 26, 27, 28, 31, None, 29, 32, None, 30)
BOX_MARGIN = 0.15


class BlazePose:
    def __init__(self, video: bool = True, model_complexity: int = 1, min_confidence: float = 0.5):
        import mediapipe as mp

        self._pose = mp.solutions.pose.Pose(
            static_image_mode=not video,
            model_complexity=model_complexity,
            enable_segmentation=True,
            min_detection_confidence=min_confidence,
            min_tracking_confidence=min_confidence,
        )

    def __call__(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Keypoints (23, 3) as (x, y, confidence) in pixels, a box (4,) and a mask (H, W);
        zeros if nobody is found."""
        height, width = rgb.shape[:2]
        result = self._pose.process(np.ascontiguousarray(rgb))
        keypoints = np.zeros((len(BLAZEPOSE_TO_KEYPOINTS), 3))
        box, mask = np.zeros(4), np.zeros((height, width), bool)
        if result.pose_landmarks is None:
            return keypoints, box, mask
        if result.segmentation_mask is not None:
            mask = np.asarray(result.segmentation_mask) > 0.5
        marks = result.pose_landmarks.landmark
        all_xy = np.array([(m.x * width, m.y * height) for m in marks])
        for k, index in enumerate(BLAZEPOSE_TO_KEYPOINTS):
            if index is None:
                continue
            mark = marks[index]
            keypoints[k] = (mark.x * width, mark.y * height, np.clip(mark.visibility, 0.0, 1.0))
        lo, hi = all_xy.min(0), all_xy.max(0)
        margin = BOX_MARGIN * (hi - lo)
        box[:2] = np.clip(lo - margin, 0, [width - 1, height - 1])
        box[2:] = np.clip(hi + margin, 0, [width - 1, height - 1])
        return keypoints, box, mask

    def close(self) -> None:
        self._pose.close()


def detect(frames: Iterable[np.ndarray], video: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keypoints (T, 23, 3), boxes (T, 4) and person masks (T, H, W) over RGB frames of one size."""
    detector = BlazePose(video=video)
    try:
        progress, results, found = Progress("BlazePose", unit="frames"), [], 0
        for frame in frames:
            results.append(detector(frame))
            found += bool(results[-1][0][:, 2].any())
            progress(len(results), person_found=found)
    finally:
        detector.close()
    return (
        np.array([r[0] for r in results]).reshape(-1, len(BLAZEPOSE_TO_KEYPOINTS), 3),
        np.array([r[1] for r in results]).reshape(-1, 4),
        np.array([r[2] for r in results]),
    )


def pck(predicted: np.ndarray, truth: np.ndarray, visible: np.ndarray, size: float, alpha: float = 0.05) -> float:
    """Fraction of visible keypoints within ``alpha * size`` pixels of the truth."""
    distance = np.linalg.norm(predicted[:, :2] - truth[:, :2], axis=1)
    return float((distance[visible] < alpha * size).mean()) if visible.any() else float("nan")
